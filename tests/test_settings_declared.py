"""The settings are declared once (progressive.settings.Settings): what derives from the
declaration, what is checked against it, and one table of inputs through the four entry points
(Python API, CLI, plugin, batch), which must give the same effective settings."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import pytest

import progressive
from progressive import settings as S
from progressive.cli.render import SETTING_FLAGS, setting_help

HERE = Path(__file__).parent
REPO = HERE.parent
SCENE = HERE / "data" / "small.xml"


# --- what derives from the declaration, or is checked against it ------------------------------


def test_every_field_is_declared_with_its_documentation():
    for f in dataclasses.fields(S.Settings):
        assert set(f.metadata) >= {"doc", "details", "choices", "sampling", "output"}
        assert f.metadata["doc"] and "\n" not in f.metadata["doc"], f.name
        assert S.field_type(f.name) is type(f.default), f.name  # the annotation is the default's
    assert "threshold : float" in S.Settings.__doc__  # help(Settings) lists them


def test_the_cli_flags_are_settings_of_the_declared_type():
    from progressive.cli import build_parser

    render = build_parser()._subparsers._group_actions[0].choices["render"]
    by_dest = {a.dest: a for a in render._actions}
    for flag, setting, _metavar, kind, _group in SETTING_FLAGS:
        assert setting in S.field_names() and kind is S.field_type(setting), flag
        action = by_dest[setting]
        assert flag in action.option_strings and action.setting == setting
        assert S.field_doc(setting) in setting_help(setting)
    help_text = " ".join(render.format_help().split())
    assert " ".join(setting_help("schedule").split()) in help_text
    assert "(one of: doubling, fixed, predictive)" in help_text


def test_a_bad_flag_value_gets_the_settings_message(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "progressive.cli",
            "render",
            str(SCENE),
            "-o",
            str(tmp_path / "x.exr"),
            "--schedule",
            "dubling",
            "-q",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip() == (
        "progressive render: error: unknown schedule 'dubling'; did "
        "you mean 'doubling'? (valid: doubling, fixed, predictive)"
    )


def test_the_job_file_keys_are_the_settings():
    from progressive.batch import jobs

    assert set(jobs._SETTINGS_KEYS) | {"preset", "threshold"} == set(S.field_names())


def test_the_plugin_takes_every_setting():
    from progressive.mitsuba import plugin

    assert set(plugin._PLUGIN_PARAMS) == set(S.field_names()) | set(S.ALIASES)
    rows = plugin._settings_rows()
    for name in S.field_names():
        assert f"     * - {name}" in rows and S.field_doc(name) in rows


def test_the_docs_settings_table_is_the_declaration():
    text = (REPO / "docs" / "settings.md").read_text(encoding="utf-8")
    assert S.settings_table() in text, (
        "regenerate: python -c 'import progressive.settings as s; print(s.settings_table())'"
    )


def test_validate_changes_nothing():
    s = S.Settings(model="MODEL1", denoise="None", unit="Relative", threshold=0.1)
    assert (s.model, s.denoise, s.unit) == ("model1", "none", "relative")
    raw = S.Settings()
    object.__setattr__(raw, "model", "MODEL1")  # as if built without normalising
    object.__setattr__(raw, "quality", 9.5)
    assert S.validate(raw) is None
    assert raw.model == "MODEL1" and raw.threshold == S.Settings().threshold


def test_the_config_file_is_read_once(tmp_path, monkeypatch):
    cfg = tmp_path / "mine.toml"
    cfg.write_text("max_spp = 64\nthreshold = 0.2\n")
    from progressive.settings import _layers  # the module that reads the files

    reads = []
    real = _layers.read_toml
    monkeypatch.setattr(
        _layers, "read_toml", lambda path, **kw: (reads.append(Path(path)), real(path, **kw))[1]
    )
    s = S.resolve(preset="final", config=cfg)
    assert (s.max_spp, s.threshold, s.unit) == (64, 0.2, "relative")
    assert reads.count(cfg) == 1


@pytest.mark.parametrize(
    "given, expected",
    [
        ({"ppd": 90.0}, {"viewing": "display", "ppd": 90.0}),
        ({"ppd": 90.0, "viewing": "life-size"}, {"viewing": "life-size"}),
        ({}, {"viewing": "life-size", "fov_deg": 35.0}),
    ],
)
def test_a_ppd_means_a_display(given, expected):
    s = S.resolve(preset="paper", **given)
    assert {k: getattr(s, k) for k in expected} == expected


def test_the_api_renders_at_the_ppd_it_is_given():
    # The bug this fixes: the API rendered paper's life-size viewing while the CLI took --ppd.
    r = progressive.render(str(SCENE), preset="paper", ppd=90, max_spp=2, min_spp=1, progress=False)
    assert r.settings.viewing == "display" and r.ppd == 90.0


# --- one table through the four entry points ---------------------------------------------------

#: Inputs (preset, then settings by field name), each given to all four entry points in their own
#: spelling. Every row caps the render at 2 spp: the settings, not the image, are compared.
TABLE = [
    {"preset": "paper", "ppd": 90.0},
    {"preset": "preview", "threshold": 0.2},
    {"preset": "draft", "quality": 9.5, "unit": "relative"},
    {"preset": "final", "threshold": 3.0, "unit": "Visibility", "schedule": "fixed"},
    {"preset": "paper", "time_limit_s": 30.0, "luminance_scale": 50.0, "model": "model1"},
    {"preset": "preview", "quality": 8.5, "ppd": 30.0, "adaptive": True, "tile_px": 8},
]
CAPS = {"min_spp": 1, "max_spp": 2}
_FLAGS = {setting: flag for flag, setting, *_ in SETTING_FLAGS}
_XML_TYPES = {str: "string", float: "float", int: "integer", bool: "boolean"}


def _via_api(row, out_dir):
    kw = {k: v for k, v in {**row, **CAPS}.items() if k != "preset"}
    kw = S.from_aliases({("time_limit" if k == "time_limit_s" else k): v for k, v in kw.items()})
    return progressive.render(
        str(SCENE), preset=row["preset"], progress=False, **kw
    ).settings.as_dict()


def _via_cli(row, out_dir):
    argv = [
        sys.executable,
        "-m",
        "progressive.cli",
        "render",
        str(SCENE),
        "-o",
        str(out_dir / "cli.exr"),
        "-q",
        "--preset",
        row["preset"],
    ]
    for key, value in {**row, **CAPS}.items():
        if key == "preset":
            continue
        argv += [_FLAGS[key]] if value is True else [_FLAGS[key], str(value)]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return json.loads((out_dir / "cli.json").read_text())["settings"]


def _via_plugin(row, out_dir):
    from progressive.mitsuba import load_scene, mitsuba_module

    params = "".join(
        f'<{_XML_TYPES[S.field_type(k)]} name="{"time_limit" if k == "time_limit_s" else k}" '
        f'value="{str(v).lower() if isinstance(v, bool) else v}"/>'
        for k, v in {**row, **CAPS}.items()
    )
    xml = (
        SCENE.read_text()
        .replace(
            '<integrator type="path">',
            f'<integrator type="perceptual">{params}<integrator type="path">',
        )
        .replace("</integrator>", "</integrator></integrator>", 1)
    )
    path = out_dir / "plugin.xml"
    path.write_text(xml)
    mi = mitsuba_module()
    scene = load_scene(str(path))
    mi.render(scene)
    return scene.integrator().last_result.settings.as_dict()


def _via_batch(row, out_dir):
    from progressive.batch import run_batch

    lines = [f'scenes = ["{SCENE}"]', 'output = "job.exr"']
    for key, value in {**row, **CAPS}.items():
        lines.append(
            f"{key} = {json.dumps(value) if not isinstance(value, bool) else str(value).lower()}"
        )
    jobs = out_dir / "jobs.toml"
    jobs.write_text("\n".join(lines) + "\n")
    result = run_batch(jobs, workers=0, progress=False)
    assert result.jobs[0].status == "done", result.jobs[0]
    return json.loads((out_dir / "job.json").read_text())["settings"]


@pytest.mark.slow
@pytest.mark.parametrize(
    "row", TABLE, ids=[",".join(f"{k}={v}" for k, v in r.items()) for r in TABLE]
)
def test_one_table_through_the_api_the_cli_the_plugin_and_batch(row, tmp_path):
    got = {}
    for name, entry in (
        ("api", _via_api),
        ("cli", _via_cli),
        ("plugin", _via_plugin),
        ("batch", _via_batch),
    ):
        folder = tmp_path / name
        folder.mkdir()
        got[name] = entry(row, folder)
    assert got["cli"] == got["api"]
    assert got["plugin"] == got["api"]
    assert got["batch"] == got["api"]
    expected = S.resolve(
        preset=row["preset"], **{k: v for k, v in {**row, **CAPS}.items() if k != "preset"}
    )
    for key in ("unit", "quality", "threshold", "viewing", "ppd", "schedule"):
        assert got["api"][key] == getattr(expected, key), key


def test_a_given_max_spp_lowers_a_presets_min_spp_but_not_a_given_one():
    """The cap the caller gives wins over a preset's floor; a floor the caller gives above the
    cap stays an error (one line, before any pass)."""
    s = progressive.resolve_settings(preset="final", max_spp=8)
    assert (s.min_spp, s.max_spp) == (8, 8)
    s = progressive.resolve_settings(preset="final", max_spp=64)
    assert (s.min_spp, s.max_spp) == (16, 64)
    with pytest.raises(ValueError, match=r"min_spp \(12\) is larger than max_spp \(8\)"):
        progressive.resolve_settings(preset="final", max_spp=8, min_spp=12)
