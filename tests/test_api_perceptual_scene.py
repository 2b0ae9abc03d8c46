"""``progressive.render`` of a scene whose integrator is already ``perceptual``.

The API does what ``progressive render`` does (tests/test_cli_perceptual_scene.py): the scene's
own settings are the render's, under the keyword arguments and over the preset's values; a bad
setting in the scene is a ``ValueError`` before any pass. Real Mitsuba on tiny scenes, and the
precedence rule itself (:func:`progressive.settings.with_scene_settings`) on plain values.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest

import progressive
from progressive import mitsuba as adapter
from progressive import settings as settings_mod

SMALL = Path(__file__).parent / "data" / "small.xml"
PATH_INTEGRATOR = """    <integrator type="path">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>"""


@pytest.fixture(scope="module")
def mi():
    adapter.select_variant("auto")
    return adapter._mi()


def wrapped_dict(**params) -> dict:
    d = adapter.default_scene_dict(resolution=16)
    d["integrator"] = {"type": "perceptual", "nested": {"type": "path", "max_depth": 3}, **params}
    return d


def wrapped_xml(tmp_path: Path, params: str) -> Path:
    xml = SMALL.read_text()
    assert PATH_INTEGRATOR in xml
    xml = xml.replace(
        PATH_INTEGRATOR,
        f"""    <integrator type="perceptual">
        <integrator type="path"><integer name="max_depth" value="3"/></integrator>
{params}
    </integrator>""",
    )
    path = tmp_path / "wrapped.xml"
    path.write_text(xml)
    return path


# --- with real Mitsuba -----------------------------------------------------------------------


def test_the_scenes_preset_and_cap_are_used(mi):
    # threshold 1e-6 is never reached in 8 spp: only the scene's max_spp can stop the run.
    r = progressive.render(wrapped_dict(preset="draft", max_spp=8, threshold=1e-6), progress=False)
    assert r.settings.preset == "draft"
    assert r.settings.max_spp == 8 and r.spp == 8 and r.stop_reason == "max_spp"
    assert r.settings.threshold == 1e-6
    # Everything the scene does not set is the draft preset's, not the default preview's.
    draft = settings_mod.resolve(preset="draft")
    # (its floor lowered to the scene's cap: the caller's max_spp wins over a preset's min_spp)
    assert r.settings.min_spp == min(draft.min_spp, 8) and r.settings.schedule == draft.schedule
    assert (r.settings.max_spp, r.settings.initial_spp) == (8, draft.initial_spp)


def test_keyword_arguments_win_over_the_scene(mi):
    scene = wrapped_dict(preset="draft", max_spp=8, quality=8.5)
    r = progressive.render(scene, preset="preview", max_spp=4, threshold=1e-6, progress=False)
    assert (r.settings.preset, r.settings.max_spp, r.spp) == ("preview", 4, 4)
    # The argument's threshold replaces the scene's quality target (no "not both" error).
    assert r.settings.threshold == 1e-6 and r.settings.quality == 0.0
    # An explicit None is "no preset" (the built-in defaults), not "the scene's".
    r = progressive.render(scene, preset=None, progress=False)
    assert r.settings.preset == "" and r.settings.max_spp == 8


def test_a_bad_preset_in_the_scene_raises_before_any_pass(mi):
    events = []
    with pytest.raises(
        ValueError,
        match=r"perceptual: unknown preset 'finall'; did you mean "
        r"'final'\?",
    ):
        progressive.render(wrapped_dict(preset="finall"), progress=events.append)
    assert events == []


def test_scene_and_argument_that_conflict_raise_before_any_pass(mi):
    # Each is valid alone; together min_spp > max_spp, the same ValueError as for arguments.
    events = []
    with pytest.raises(ValueError, match=r"min_spp \(16\) is larger than max_spp \(8\)"):
        progressive.render(wrapped_dict(max_spp=8), min_spp=16, progress=events.append)
    assert events == []


def test_the_same_through_an_xml_file(mi, tmp_path):
    path = wrapped_xml(
        tmp_path,
        """        <string name="preset" value="draft"/>
        <integer name="max_spp" value="8"/>
        <float name="threshold" value="1e-6"/>""",
    )
    r = progressive.render(path, progress=False)
    assert (r.settings.preset, r.settings.max_spp, r.spp) == ("draft", 8, 8)
    r = progressive.render(path, max_spp=4, progress=False)
    assert (r.settings.preset, r.spp) == ("draft", 4)
    bad = wrapped_xml(tmp_path, '        <string name="preset" value="finall"/>')
    with pytest.raises(ValueError, match="unknown preset 'finall'"):
        progressive.render(bad, progress=False)


# --- the precedence rule, on plain values ----------------------------------------------------


def wrapper(preset=None, **overrides):
    """What the rule reads of a scene's perceptual integrator."""
    return SimpleNamespace(preset=preset, overrides=overrides)


@pytest.mark.parametrize(
    "preset, config, scene_preset, expected",
    [
        (settings_mod.PRESET_NOT_GIVEN, None, None, settings_mod.DEFAULT_PRESET),
        (settings_mod.PRESET_NOT_GIVEN, None, "draft", "draft"),
        (settings_mod.PRESET_NOT_GIVEN, "my.toml", "draft", None),  # the config file replaces it
        ("final", None, "draft", "final"),
        (None, None, "draft", None),
    ],
)
def test_which_preset(preset, config, scene_preset, expected):
    got, _ = settings_mod.with_scene_settings(
        preset=preset, config=config, scene=wrapper(scene_preset)
    )
    assert got == expected


def test_overrides_layer_and_targets_replace_each_other():
    scene = wrapper("draft", max_spp=8, quality=8.5, schedule="fixed")
    _, o = settings_mod.with_scene_settings(overrides={"max_spp": 4, "min_spp": None}, scene=scene)
    assert o == {"max_spp": 4, "quality": 8.5, "schedule": "fixed"}
    _, o = settings_mod.with_scene_settings(overrides={"threshold": 0.1}, scene=scene)
    assert o == {"max_spp": 8, "schedule": "fixed", "threshold": 0.1}
    _, o = settings_mod.with_scene_settings(
        overrides={"quality": 9.0}, scene=wrapper(threshold=0.2)
    )
    assert o == {"quality": 9.0}
    # No scene settings: the caller's, with None dropped.
    assert settings_mod.with_scene_settings(overrides={"max_spp": None}) == (
        settings_mod.DEFAULT_PRESET,
        {},
    )


def test_the_default_is_honest_in_the_signature():
    import inspect

    default = inspect.signature(progressive.render).parameters["preset"].default
    assert default is settings_mod.PRESET_NOT_GIVEN
    assert repr(default) == f"<the scene's preset, else {settings_mod.DEFAULT_PRESET!r}>"
