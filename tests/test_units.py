"""The unit registry (progressive.units): look-up, what derives from it, and a loop that asks the
unit instead of comparing itself (a higher-is-better unit registered for the test, as the JOD
unit will be)."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest
from fake_denoiser import BlurDenoiser
from fake_renderer import FakeRenderer

import progressive.denoise as dn
from progressive import loop
from progressive import settings as settings_mod
from progressive.settings import Settings
from progressive.units import UNITS, FrameEstimator, Unit, get_unit, register_unit, unit_names

PACKAGE = Path(__file__).resolve().parents[1] / "progressive"


# --- the registry ---------------------------------------------------------------------------


def test_the_shipped_units_in_registration_order():
    assert unit_names()[:3] == ("visibility", "relative", "jod")
    for name in unit_names():
        unit = get_unit(name)
        assert unit.name == name
        assert unit.description and "\n" not in unit.description
        assert unit.label


def test_look_up_ignores_case():
    assert get_unit("Visibility") is get_unit("visibility")
    assert get_unit("RELATIVE") is UNITS["relative"]


def test_an_unknown_unit_lists_the_valid_ones():
    with pytest.raises(
        ValueError,
        match=r"unknown unit 'visibilty'; did you mean 'visibility'\? "
        r"\(valid: visibility, relative, jod",
    ):
        get_unit("visibilty")
    with pytest.raises(TypeError, match="unit must be a name"):
        get_unit(3)


def test_registration_checks_the_entry():
    with pytest.raises(TypeError, match="must be a progressive.units.Unit"):
        register_unit("visibility")

    class Shouting(Unit):
        name = "LOUD"

    with pytest.raises(ValueError, match="lower case"):
        register_unit(Shouting())

    class Impostor(Unit):
        name = "visibility"

    with pytest.raises(ValueError, match="already registered"):
        register_unit(Impostor())
    assert type(UNITS["visibility"]).__name__ == "Visibility"


def test_settings_take_their_units_from_the_registry():
    assert settings_mod.UNITS == unit_names()
    assert settings_mod.choices("unit") == unit_names()
    with pytest.raises(
        ValueError, match=r"unknown unit 'joules' \(valid: visibility, relative, jod"
    ):
        Settings(unit="joules")
    # Case-insensitive as the registry; the settings hold the registered name.
    assert Settings(unit="Relative", threshold=0.1).unit == "relative"


def test_the_cli_takes_its_unit_help_from_the_registry():
    from progressive.cli import build_parser

    parser = build_parser()
    render = parser._subparsers._group_actions[0].choices["render"]
    text = " ".join(render.format_help().split())
    for name, unit in UNITS.items():
        assert f"{name}: {unit.description}" in text
    assert render.parse_args(["--unit", "Relative"]).unit == "Relative"  # Settings lowers it


def test_nothing_outside_the_registry_branches_on_a_unit_name():
    # The loop, the outputs and the settings ask the unit; a comparison with a unit's name
    # (`unit == "visibility"`, `in ("relative", ...)`) anywhere in the package is a branch the
    # registry should own.
    names = set(unit_names())
    found = []
    for path in PACKAGE.rglob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if not isinstance(node, ast.Compare):
                continue
            operands = [node.left, *node.comparators]
            strings = {
                c.value
                for o in operands
                for c in ast.walk(o)
                if isinstance(c, ast.Constant) and isinstance(c.value, str)
            }
            if strings & names:
                found.append(f"{path.relative_to(PACKAGE.parent)}:{node.lineno}")
    assert found == []


# --- a unit that rises towards its target, as a JOD does --------------------------------------


class _RisingEstimator(FrameEstimator):
    divides_by_mean = False

    def _prepare(self, image):
        return np.asarray(image, np.float64)

    def estimate(self, current, previous, *, spp_before, pass_spp):
        if current is None or previous is None:
            return None
        change = float(np.sqrt(np.mean((current - previous) ** 2)))
        return 10.0 - 20.0 * change * math.sqrt(spp_before / pass_spp)

    def tile_estimates(self, current, previous, *, correction=1.0):
        return None

    def guard(self, estimate, previous, *, spp_before, spp_after):
        return estimate  # a score needs no 1/sqrt(N) floor


class _Rising(Unit):
    name = "rising"
    description = "a test score, 10 = perfect"
    label = "score"
    symbol = "pts"
    higher_is_better = True
    log_axis = False

    def meets(self, estimate, target):
        return estimate >= target

    def short_of(self, estimate, target):
        return estimate < target

    def better(self, a, b):
        return a > b

    def target_for(self, quality_jod):
        return float(quality_jod)

    def quality_for(self, target):
        return float(target)

    def jod_range(self):
        return 0.0, 10.0

    def spp_needed(self, spp, estimate, target, *, margin=1.0):
        return 2.0 * np.asarray(spp, np.float64)  # no model of the need: doubling

    def estimator(self, settings):
        return _RisingEstimator(settings)


@pytest.fixture
def rising():
    unit = register_unit(_Rising())
    yield unit
    UNITS.pop(unit.name)


def _clean():
    return np.full((32, 32, 3), 0.5)


def test_the_loop_stops_when_the_unit_says_the_target_is_met(rising):
    s = Settings(
        unit="rising",
        quality=9.0,
        schedule="predictive",
        min_spp=1,
        max_spp=4096,
        viewing="display",
        ppd=30.0,
    )
    assert s.threshold == 9.0 and s.target()["quality_jod"] == 9.0
    r = loop.run(FakeRenderer(_clean(), sigma=0.2), s, seed=0)
    estimates = [p.estimated_error for p in r.passes if p.estimated_error is not None]
    # Rising, and the stop at the first pass that reached 9 (comparing `<=` itself, the loop
    # would have stopped at the first, lowest estimate).
    assert r.stop_reason == "converged"
    assert estimates[-1] >= 9.0 and all(e < 9.0 for e in estimates[:-1])
    assert len(estimates) >= 3
    assert rising.format(r.estimated_error, ".2f").endswith(" pts")


def test_the_progress_bar_writes_values_in_the_unit(rising):
    import io

    from progressive.progress import ProgressBar
    from progressive.result import ProgressEvent

    out = io.StringIO()
    bar = ProgressBar(stream=out)
    bar(
        ProgressEvent(
            8, 3, 8.5, 9.0, 64, 16, 1.0, None, done=True, stop_reason="converged", unit="rising"
        )
    )
    # A quality (higher is better) reads as an estimate against its target, in its unit.
    assert "8.5000 pts estimated, target 9 pts" in out.getvalue()


def test_the_progress_bar_names_the_quality_and_where_the_jod_stop_waits():
    # The jod unit's stop waits 0.05 above the quality asked for: the bar names both, the
    # quality as the summary line does; a threshold given as such is shown alone.
    import io

    import progressive
    from progressive.progress import ProgressBar
    from progressive.result import ProgressEvent

    def line(**kw):
        out = io.StringIO()
        ProgressBar(stream=out)(
            ProgressEvent(8, 3, 9.52, 9.55, 64, 16, 1.0, None, unit="jod", **kw)
        )
        return out.getvalue()

    assert "9.52 JOD estimated, target 9.5 JOD (stops at 9.55)," in line(quality=9.5)
    assert "9.52 JOD estimated, target 9.55 JOD," in line()
    events = []
    r = progressive.render_renderer(
        FakeRenderer(_clean(), sigma=0.2),
        preset="final",
        overrides={"max_spp": 64},
        progress=events.append,
    )
    assert events and {e.quality for e in events} == {9.5} and r.settings.threshold == 9.55


def test_a_unit_without_an_energy_form_needs_its_own_denoised_judge(rising, monkeypatch):
    monkeypatch.setitem(dn.DENOISERS, "oidn", lambda: BlurDenoiser(0.7))
    s = Settings(unit="rising", threshold=9.0, denoise="oidn", viewing="display", ppd=30.0)
    with pytest.raises(ValueError, match="unit 'rising' has no denoised estimator"):
        loop.run(FakeRenderer(_clean(), sigma=0.2), s, seed=0)


def test_the_energy_forms_keep_their_denoise_names():
    from progressive.units.relative import RelativeEnergy
    from progressive.units.visibility import VisibilityEnergy

    assert dn.SpectralUnit is RelativeEnergy and dn.VisibilityUnit is VisibilityEnergy
    s = Settings(viewing="display", ppd=30.0)
    assert isinstance(get_unit("visibility").energy(s), VisibilityEnergy)
    assert isinstance(get_unit("relative").energy(s), RelativeEnergy)
    assert isinstance(get_unit("relative").energy(s), dn.ErrorUnit)  # the protocol
