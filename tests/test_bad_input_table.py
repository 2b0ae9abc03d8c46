"""Every kind of bad input, as one table: the CLI, the Python API, job files and config files.

What a user gets is the same everywhere: the library raises a ``TypeError`` or ``ValueError``
(or an ``OSError`` kind for files) whose message names the problem and the fix; the command
prints it as one line on stderr, exits 2, writes nothing, and never shows a traceback. The
refusal comes before any rendering, so the command runs in this process
(``progressive.cli.main``) and a case costs milliseconds, Mitsuba's first import aside.

Each row is one distinct input and the part of the message it must give. The cases already told
in other files (the breaks of ``test_bad_input_breaks.py``, the job files of ``test_batch.py``)
are not repeated here.
"""

from __future__ import annotations

import json
import math
import threading
from pathlib import Path

import numpy as np
import pytest
from bad_files import corrupt_png, image_pair
from cli_errors import main_error

import metric_core as mc
import progressive
from progressive import batch, loop
from progressive import settings as settings_mod
from progressive.mitsuba import parse_defines

DATA = Path(__file__).parent / "data"
SCENE = DATA / "small.xml"
BIG = 2**32
HUGE = 99999999999999999999


# --- files the cases refer to ---------------------------------------------------------------


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Images, scenes and sidecars for the cases, made once; ``{name}`` in a case is its path."""
    d = tmp_path_factory.mktemp("inputs")
    image_pair(d, seed=7)
    a = mc.read_image(d / "a.exr")
    rng = np.random.default_rng(8)
    mc.write_exr(d / "wide.exr", rng.uniform(0.1, 1.0, (24, 40, 3)).astype(np.float32))
    mc.write_exr(d / "tiny.exr", np.ones((4, 4, 3), np.float32))
    nan = a.copy()
    nan[3, 5, 0] = np.nan
    mc.write_exr(d / "nan.exr", nan)
    mc.write_exr(d / "neg.exr", a - 0.5)
    corrupt_png(d / "bad.png")
    (d / "notes.txt").write_text("not an image\n")
    (d / "folder").mkdir()
    (d / "file").write_text("a file where a folder should be\n")
    (d / "broken.xml").write_text('<scene version="3.0.0"><shape type="no_such_plugin"/></scene>')
    (d / "bsdf.xml").write_text('<bsdf version="3.0.0" type="diffuse"/>')
    (d / "notxml.xml").write_text("<scene version=")
    (d / "bad.toml").write_text("threshold = [\n")
    (d / "latin1.toml").write_bytes("threshold = 0.1 # \xe9\n".encode("latin-1"))
    (d / "empty.json").write_text("{}")
    (d / "notjson.json").write_text("{not json")
    settings = progressive.Settings().as_dict()
    (d / "a.json").write_text(json.dumps({"output": str(d / "a.exr"), "settings": settings}))
    (d / "other.json").write_text(json.dumps({"output": str(d / "zz.exr"), "settings": settings}))
    (d / "jobs.toml").write_text(f'scenes = ["{SCENE}"]\noutput = "out/{{seed}}.exr"\n')
    return {
        p.stem if p.suffix not in (".json", ".toml", ".xml") else p.name: p for p in d.iterdir()
    } | {"dir": d}


def _expand(value, files, tmp):
    if not isinstance(value, str):
        return value
    names = {k.replace(".", "_"): str(v) for k, v in files.items()}
    return value.format(scene=SCENE, tmp=tmp, **names)


# --- the command line -------------------------------------------------------------------------

R = ["render", "{scene}", "-o", "{tmp}/out/o.exr", "-q"]  # a render that would write
B = ["batch", "{scene}", "-o", "{tmp}/out/{{seed}}.exr", "--workers", "0", "-q"]
AB = ["{a}", "{b}"]

CLI_CASES = [
    # render: numbers
    (R + ["--threshold", "abc"], "argument --threshold: invalid float value: 'abc'"),
    (R + ["--threshold", ""], "argument --threshold: invalid float value: ''"),
    # a number that starts with '-' after an option is its value, as with '='
    (R + ["--threshold", "-inf"], "threshold must be a finite number"),
    (R + ["--thresh", "-inf"], "threshold must be a finite number"),
    (R + ["--qual", "-1"], "quality must be a JOD between 0 and 10"),
    (R + ["--threshold", "-1e3"], "threshold must be positive"),
    (R + ["--threshold=-inf"], "threshold must be a finite number"),
    (R + ["--quality", "-inf"], "quality must be a finite number"),
    # a value left out, or one that is no number, is argparse's "expected one argument"
    (["render", "{scene}", "-o"], "argument -o/--output: expected one argument (see --help)"),
    (R + ["--threshold", "-x"], "argument --threshold: expected one argument (see --help)"),
    (R + ["--threshold", "1e400"], "threshold must be a finite number"),
    (R + ["--threshold", "-1"], "threshold must be positive"),
    (R + ["--threshold", "0"], "threshold must be positive"),
    (R + ["--quality", "abc"], "argument --quality: invalid float value"),
    (R + ["--quality", "nan"], "quality must be a finite number"),
    (R + ["--quality", "inf"], "quality must be a finite number"),
    (R + ["--quality", "-1"], "quality must be a JOD between"),
    (R + ["--quality", "11"], "quality must be a JOD between"),
    (R + ["--quality", "6.5", "--unit", "visibility"], "quality must be a JOD between"),
    (R + ["--quality", "10"], "quality must be a JOD between 0 and 10"),
    (R + ["--min-spp", "abc"], "argument --min-spp: invalid int value"),
    (R + ["--min-spp", "1.5"], "argument --min-spp: invalid int value: '1.5'"),
    (R + ["--min-spp", "0"], "min_spp must be a whole number of samples per pixel from 1"),
    (R + ["--min-spp", "-1"], "min_spp must be a whole number of samples per pixel from 1"),
    (R + ["--max-spp", "abc"], "argument --max-spp: invalid int value"),
    (R + ["--max-spp", "8.0"], "argument --max-spp: invalid int value"),
    (R + ["--max-spp", "0"], "max_spp must be a whole number of samples"),
    (R + ["--max-spp", "-5"], "max_spp must be a whole number of samples"),
    (R + ["--max-spp", str(BIG)], "max_spp must be a whole number of samples"),
    (R + ["--min-spp", "64", "--max-spp", "8"], "min_spp (64) is larger than max_spp (8)"),
    (R + ["--time-limit", "abc"], "argument --time-limit: invalid float value"),
    (R + ["--time-limit", "-1"], "time_limit_s must be 0 (none) or positive seconds"),
    (R + ["--time-limit=-inf"], "time_limit_s must be a finite number"),
    (R + ["--ppd", "abc"], "argument --ppd: invalid float value"),
    (R + ["--ppd", "0"], "ppd must be positive"),
    (R + ["--ppd", "-60"], "ppd must be positive"),
    (R + ["--ppd", "nan"], "ppd must be a finite number"),
    (R + ["--ppd", "inf"], "ppd must be a finite number"),
    (R + ["--luminance-scale", "abc"], "argument --luminance-scale: invalid float value"),
    (R + ["--luminance-scale", "0"], "luminance_scale must be positive"),
    (R + ["--luminance-scale", "-100"], "luminance_scale must be positive"),
    (R + ["--luminance-scale", "nan"], "luminance_scale must be a finite number"),
    (R + ["--adaptive", "--tile", "abc"], "argument --tile: invalid int value"),
    (R + ["--adaptive", "--tile", "3"], "tile_px must be at least 4 pixels"),
    (R + ["--adaptive", "--tile", "0"], "tile_px must be at least 4 pixels"),
    (R + ["--adaptive", "--tile", "-16"], "tile_px must be at least 4 pixels"),
    (R + ["--seed", "-1"], "seed must be in [0, 2**32)"),
    (R + ["--seed", str(BIG)], "seed must be in [0, 2**32)"),
    (R + ["--seed", "abc"], "argument --seed: invalid int value"),
    (R + ["--sensor", "abc"], "argument --sensor: invalid int value"),
    (R + ["--sensor", "5"], "sensor index 5 out of range: the scene has 1 sensor(s)"),
    (R + ["--sensor", "-1"], "sensor index -1 out of range"),
    # render: names
    # The settings' own messages, as for the same value in a file, a scene or an argument.
    (R + ["--unit", "jnd"], "unknown unit 'jnd'; did you mean 'jod'? (valid: visibility, relative"),
    (
        R + ["--schedule", "linear"],
        "unknown schedule 'linear' (valid: doubling, fixed, predictive)",
    ),
    (R + ["--denoise", "optix"], "unknown denoise 'optix' (valid: none, oidn)"),
    (R + ["--model", "modle3"], "unknown model 'modle3'; did you mean 'model3'?"),
    (R + ["--model", "mse"], "model 'mse' cannot drive the stop"),
    (R + ["--model", "model2"], "model 'model2' cannot drive the stop"),
    (R + ["--preset", "fianl"], "unknown preset 'fianl'; did you mean 'final'?"),
    (R + ["--preset", "nope"], "unknown preset 'nope'"),
    (R + ["--preset", ""], "unknown preset ''"),
    (R + ["-m", "llvm_ad_rgbx"], "unknown Mitsuba variant 'llvm_ad_rgbx'; did you mean"),
    (R + ["-m", "nope"], "unknown Mitsuba variant 'nope'"),
    # render: combinations
    (
        R + ["--quality", "9", "--threshold", "0.1"],
        "argument --threshold: not allowed with argument --quality",
    ),
    (
        R + ["--preset", "draft", "--config", "{bad_toml}"],
        "argument --config: not allowed with argument --preset",
    ),
    (
        R + ["--denoise", "oidn", "--adaptive"],
        'adaptive = true cannot be combined with denoise = "oidn"',
    ),
    (
        ["render", "-D", "width=8", "-o", "{tmp}/out/o.exr", "-q"],
        "-D sets parameters of a scene XML file; give one, or drop -D",
    ),
    (R + ["--nope"], "unrecognized arguments: --nope"),
    (R + ["extra.xml"], "unrecognized arguments: extra.xml"),
    # render: -D
    (R + ["-D", "noequals"], "bad -D 'noequals': expected key=value"),
    (R + ["-D", "=3"], "bad -D '=3': expected key=value with key a name"),
    (R + ["-D", "1x=3"], "bad -D '1x=3': expected key=value with key a name"),
    (R + ["-D", "wi dth=3"], "bad -D 'wi dth=3'"),
    (R + ["-D", "parallel=1"], "-D parallel: Mitsuba's loader takes this name"),
    (R + ["-D", "nosuch=3"], "-D nosuch: scene"),
    (R + ["-D", "width=abc"], 'could not parse integer value "abc"'),
    (R + ["-D", "width=-4"], "could not load scene"),
    (R + ["-D", "max_depth=x"], 'could not parse integer value "x"'),
    # render: files
    (["render", "{dir}/missing.xml", "-o", "{tmp}/out/o.exr", "-q"], "scene file not found"),
    (["render", "{folder}", "-o", "{tmp}/out/o.exr", "-q"], "scene path is not a file"),
    (["render", "{broken_xml}", "-o", "{tmp}/out/o.exr", "-q"], "no_such_plugin"),
    (["render", "{bsdf_xml}", "-o", "{tmp}/out/o.exr", "-q"], "not a <scene>"),
    (["render", "{notxml_xml}", "-o", "{tmp}/out/o.exr", "-q"], "could not load scene"),
    (["render", "{scene}", "-o", "{tmp}/out/o.png", "-q"], "must end in .exr"),
    (["render", "{scene}", "-o", "{tmp}/out/o", "-q"], "must end in .exr"),
    (["render", "{scene}", "-o", "{file}/o.exr", "-q"], "is a file"),
    (["render", "{scene}", "-o", "/sys/o.exr", "-q"], "cannot create files in /sys"),
    (R + ["--config", "{dir}/missing.toml"], "config file not found"),
    (R + ["--config", "{bad_toml}"], "is not valid TOML"),
    (R + ["--config", "{latin1_toml}"], "is not valid TOML"),
    # compare
    (["compare", "{a}"], "compare needs two images"),
    (["compare"], "compare needs two images"),
    (["compare", *AB], "give the viewing geometry: --fov DEG"),
    (
        ["compare", *AB, "--fov", "40", "--ppd", "60"],
        "argument --ppd: not allowed with argument --fov",
    ),
    (["compare", *AB, "--fov", "abc"], "argument --fov: invalid float value"),
    (["compare", *AB, "--fov", "nan"], "fov_deg must be a positive finite number"),
    (["compare", *AB, "--fov", "inf"], "fov_deg must be a positive finite number"),
    (["compare", *AB, "--fov", "0"], "fov_deg must be a positive finite number"),
    (["compare", *AB, "--fov", "-35"], "fov_deg must be a positive finite number"),
    (["compare", *AB, "--fov", "400"], "fov_deg must be below 360 degrees"),
    (["compare", *AB, "--ppd", "0"], "ppd must be a positive finite number"),
    (["compare", *AB, "--ppd", "-67"], "ppd must be a positive finite number"),
    (["compare", *AB, "--ppd", "nan"], "ppd must be a positive finite number"),
    (["compare", *AB, "--ppd", "x"], "argument --ppd: invalid float value"),
    (
        ["compare", *AB, "--fov", "40", "--model", "modle1"],
        "unknown model 'modle1'; did you mean 'model1'?",
    ),
    (["compare", *AB, "--fov", "40", "--csf", "daly_papr"], "unknown CSF 'daly_papr'"),
    (["compare", *AB, "--fov", "40", "--boundary", "mirrr"], "unknown boundary 'mirrr'"),
    (
        ["compare", *AB, "--fov", "40", "--luminance-scale", "0"],
        "luminance_scale must be a positive finite number",
    ),
    (
        ["compare", *AB, "--fov", "40", "--luminance-scale", "-1"],
        "luminance_scale must be a positive finite number",
    ),
    (
        ["compare", *AB, "--fov", "40", "--luminance-scale", "nan"],
        "luminance_scale must be a positive finite number",
    ),
    (["compare", *AB, "--fov", "40", "--map", "{tmp}/out/m.jpg"], "--map writes a PNG heat map"),
    (
        ["compare", *AB, "--fov", "40", "--map", "{tmp}/out/m.png", "--tile", "0"],
        "tile_px must be a positive integer",
    ),
    (
        ["compare", *AB, "--fov", "40", "--map", "{tmp}/out/m.png", "--tile", "-3"],
        "tile_px must be a positive integer",
    ),
    (
        ["compare", *AB, "--fov", "40", "--map", "{tmp}/out/m.png", "--tile", "x"],
        "argument --tile: invalid int value",
    ),
    (["compare", "{a}", "{dir}/missing.exr", "--fov", "40"], "image file not found"),
    (["compare", "{a}", "{notes}", "--fov", "40"], "unsupported image format '.txt'"),
    (["compare", "{a}", "{folder}", "--fov", "40"], "is a folder: give an image file"),
    (["compare", "{a}", "{wide}", "--fov", "40"], "images differ in shape"),
    (["compare", "{tiny}", "{tiny}", "--fov", "40"], "images must be at least 8x8"),
    (["compare", "{a}", "{nan}", "--fov", "40"], "has 1 NaN/Inf values (first at row 3, column 5)"),
    (["compare", "{neg}", "{a}", "--fov", "40"], "negative values"),
    (["compare", *AB, "--like", "{dir}/missing.json"], "--like file not found"),
    (["compare", *AB, "--like", "{folder}"], "is a folder: give a render's OUT.json"),
    (["compare", *AB, "--like", "{empty_json}"], "is not a render's JSON sidecar"),
    (["compare", *AB, "--like", "{notjson_json}"], "is not a render's JSON sidecar"),
    (["compare", *AB, "--like", "{other_json}"], "neither"),
    (["compare", *AB, "--like", "{a_json}", "--fov", "40"], "drop --fov"),
    (["compare", *AB, "--like", "{a_json}", "--ppd", "60"], "drop --ppd"),
    (["compare", *AB, "--like", "{a_json}", "--csf", "daly"], "drop --csf"),
    (["compare", *AB, "--like", "{a_json}", "--luminance-scale", "2"], "drop --luminance-scale"),
    (["compare", *AB, "--like", "{a_json}", "--map", "{tmp}/out/m.png"], "drop --map"),
    (["compare", "{a}", "{tiny}", "--like", "{a_json}"], "images must be at least 8x8"),
    # batch
    (["batch", "-q"], "give a job file or scene files"),
    (["batch", "{jobs_toml}", "{scene}", "-q"], "give one job file, or scene files, not both"),
    (["batch", "{dir}/missing.toml", "-q"], "job file not found"),
    (["batch", "{folder}/*.xml", "-q", "--workers", "0"], "matches no file"),
    (["batch", "{dir}/missing.xml", "-q", "--workers", "0"], "scene not found"),
    (B + ["--workers", "-1"], "--workers must be at least 1 (or 0"),
    (B[:-3] + ["--workers", "x", "-q"], "argument --workers: invalid int value"),
    (B + ["--threads-per-worker", "0"], "--threads-per-worker must be at least 1"),
    (B + ["--retries", "-1"], "--retries must be 0 or more"),
    (B[:-3] + ["--scheduler", "localhost:8786", "-q"], "bad scheduler address 'localhost:8786'"),
    (
        B[:-3] + ["--scheduler", "tcp://h:1", "--workers", "2", "-q"],
        "--workers sets the size of the local cluster",
    ),
    (B + ["--scheduler", "tcp://h:1"], "--workers 0 runs the jobs in this process"),
    (
        B[:-3] + ["--scheduler", "tcp://h:1", "--threads-per-worker", "2", "-q"],
        "--threads-per-worker sets up the local cluster",
    ),
    (B + ["--summary", "{folder}"], "is a folder: give a .json file name"),
    (B + ["--summary", "{file}/s.json"], "is a file, not a folder"),
    (["batch", "{scene}", "-o", "{tmp}/out/x.png", "--workers", "0", "-q"], "must end in .exr"),
    (
        ["batch", "{scene}", "-o", "{tmp}/out/{{sede}}.exr", "--workers", "0", "-q"],
        "unknown placeholder '{sede}'; did you mean 'seed'?",
    ),
    (
        ["batch", "{scene}", "-o", "{tmp}/out/{{seed.real}}.exr", "--workers", "0", "-q"],
        "a field is a placeholder name",
    ),
    (
        [
            "batch",
            "{scene}",
            "-o",
            "{tmp}/out/x.exr",
            "--seed",
            "0",
            "--seed",
            "1",
            "--workers",
            "0",
            "-q",
        ],
        "two jobs write",
    ),
    (B + ["--seed", "-1"], "seed must be in [0, 2**32) (seeds are 32-bit), got -1"),
    (B + ["--seed", str(BIG)], "seed must be in [0, 2**32)"),
    (B + ["--max-spp", "0"], "max_spp must be a whole number of samples"),
    (B + ["--max-spp", str(HUGE)], "max_spp must be a whole number of samples"),
    (B + ["--threshold", "-1"], "threshold must be positive"),
    (B + ["--threshold", "nan"], "threshold must be a finite number"),
    (B + ["--preset", "previw"], "unknown preset 'previw'; did you mean 'preview'?"),
    (B + ["-m", "scalar_rbg"], "unknown Mitsuba variant 'scalar_rbg'"),
    (B + ["-D", "noequals"], "bad -D 'noequals'"),
    (B + ["-D", "2=3"], "bad -D '2=3'"),
    # batch: -D values and scene files Mitsuba's parser refuses, before any job renders
    (B + ["-D", "width=abc"], 'could not parse integer value "abc"'),
    (B + ["-D", "nosuch=3"], "-D nosuch: scene"),
    (B + ["-D", "parallel=1"], "-D parallel: Mitsuba's loader takes this name"),
    (
        ["batch", "{notxml_xml}", "-o", "{tmp}/out/{{seed}}.exr", "--workers", "0", "-q"],
        "could not load scene",
    ),
]


def _cli_id(case):
    argv, _ = case
    return " ".join(a.replace("{", "").replace("}", "") for a in argv[:1] + argv[1:])[:90]


@pytest.mark.parametrize("argv, message", CLI_CASES, ids=[_cli_id(c) for c in CLI_CASES])
def test_the_command_refuses_in_one_line(files, tmp_path, capsys, argv, message):
    main_error(capsys, [_expand(a, files, tmp_path) for a in argv], message)
    written = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert written == [], written  # refused before anything was rendered or written


# --- config files (--config FILE, config=) -----------------------------------------------------

CONFIG_CASES = [
    ("max_sp = 16", "unknown key 'max_sp'; did you mean 'max_spp'?"),
    ("tresholds = 0.1", "unknown key 'tresholds'"),
    ('threshold = "0.1"', "'threshold' must be float, got '0.1'"),
    ("threshold = true", "'threshold' must be float, got True"),
    ("threshold = [0.1]", "'threshold' must be float"),
    ("threshold = 0", "threshold must be positive"),
    ("threshold = -0.5", "threshold must be positive"),
    ("threshold = nan", "threshold must be a finite number"),
    ("threshold = inf", "threshold must be a finite number"),
    ('quality = "high"', "'quality' must be float"),
    ("quality = -1", "quality must be a JOD between"),
    ("quality = 10", "quality must be a JOD between"),
    ("quality = nan", "quality must be a finite number"),
    ("quality = 9\nthreshold = 0.1", "give quality (a JOD) or threshold, not both"),
    ('min_spp = "4"', "'min_spp' must be int"),
    ("min_spp = 1.5", "'min_spp' must be int, got 1.5"),
    ("min_spp = 0", "min_spp must be a whole number of samples"),
    ("min_spp = -4", "min_spp must be a whole number of samples"),
    (f"min_spp = {BIG}", "min_spp must be a whole number of samples"),
    ("min_spp = 64\nmax_spp = 8", "min_spp (64) is larger than max_spp (8)"),
    ("max_spp = 0", "max_spp must be a whole number of samples"),
    ("max_spp = true", "'max_spp' must be int, got True"),
    ("initial_spp = 0", "initial_spp must be a whole number of samples"),
    (f"initial_spp = {BIG + 7}", "initial_spp must be a whole number of samples"),
    ("increment_spp = -3", "increment_spp must be a whole number of samples"),
    ("region_min_spp = 0", "region_min_spp must be a whole number of samples"),
    ("time_limit_s = -1", "time_limit_s must be 0 (none) or positive seconds"),
    ("time_limit_s = nan", "time_limit_s must be a finite number"),
    ("time_limit_s = inf", "time_limit_s must be a finite number"),
    ('time_limit_s = "1m"', "'time_limit_s' must be float"),
    ("luminance_scale = 0", "luminance_scale must be positive"),
    ("luminance_scale = -100", "luminance_scale must be positive"),
    ("luminance_scale = inf", "luminance_scale must be a finite number"),
    ("ppd = 0", "ppd must be positive"),
    ("ppd = -60", "ppd must be positive"),
    ("ppd = nan", "ppd must be a finite number"),
    ("fov_deg = -1", "fov_deg must be 0 (from the sensor) or in (0, 360) degrees"),
    ("fov_deg = 360", "fov_deg must be 0 (from the sensor) or in (0, 360) degrees"),
    ("fov_deg = inf", "fov_deg must be a finite number"),
    ("calibration = 0", "calibration must be positive"),
    ("calibration = -2", "calibration must be positive"),
    ("calibration = nan", "calibration must be a finite number"),
    ("tile_px = 3", "tile_px must be at least 4 pixels"),
    ("tile_px = 0", "tile_px must be at least 4 pixels"),
    ("tile_px = 16.5", "'tile_px' must be int"),
    ('unit = "jnd"', "unknown unit 'jnd'"),
    ("unit = 1", "'unit' must be str"),
    ('model = "modle3"', "unknown model 'modle3'; did you mean 'model3'?"),
    ('model = "mse"', "model 'mse' cannot drive the stop"),
    ('schedule = "doubl"', "unknown schedule 'doubl'; did you mean 'doubling'?"),
    ("schedule = true", "'schedule' must be str"),
    ('viewing = "lifesize"', "unknown viewing 'lifesize'; did you mean 'life-size'?"),
    ('estimator = "complx"', "unknown estimator 'complx'; did you mean 'complex'?"),
    ('denoise = "optix"', "unknown denoise 'optix'"),
    ('denoise = "oidn"\nadaptive = true', "adaptive = true cannot be combined with denoise"),
    ('csf = "daly_papr"', "unknown CSF 'daly_papr'"),
    ('decay_guard = "yes"', "'decay_guard' must be true or false, got 'yes'"),
    ("decay_guard = 1", "'decay_guard' must be true or false, got 1"),
    ('adaptive = "true"', "'adaptive' must be true or false"),
    ("preset = 3", "'preset' must be str"),
    ("[settings]\nthreshold = 0.1", "unknown key 'settings'"),
    ("threshold = 0.1\nthreshold = 0.2", "is not valid TOML"),
    ("threshold 0.1", "is not valid TOML"),
]


@pytest.mark.parametrize(
    "text, message", CONFIG_CASES, ids=[c[0].replace("\n", "; ")[:60] for c in CONFIG_CASES]
)
def test_a_config_file_is_refused_in_one_line(tmp_path, capsys, text, message):
    config = tmp_path / "mine.toml"
    config.write_text(text + "\n", encoding="utf-8")
    main_error(
        capsys,
        ["render", SCENE, "-o", tmp_path / "out" / "o.exr", "--config", config, "-q"],
        message,
    )
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").iterdir())
    # The API reads the same file the same way.
    with pytest.raises((ValueError, TypeError), match=_literal(message)):
        settings_mod.resolve(preset=None, config=config)


def _literal(message: str) -> str:
    import re

    return re.escape(message)


# --- job files (progressive batch JOBS.toml, batch.load_jobs) --------------------------------

S = f'scenes = ["{SCENE}"]\n'
O = 'output = "out/{seed}.exr"\n'

JOB_CASES = [
    ('sceens = ["x.xml"]\n', "unknown key 'sceens'; did you mean 'scenes'?"),
    (S + 'seeds = [1]\nvarient = "auto"\n', "unknown key 'varient'; did you mean 'variant'?"),
    ("scenes = []\n", "'scenes' is an empty list"),
    ("scenes = 3\n", "'scenes' must be str"),
    ("scenes = [3]\n", "'scenes' must be str"),
    (S + f'scene = "{SCENE}"\n', "give 'scenes' or 'scene', not both"),
    ('scenes = ["folder"]\n', "scene is not a file"),
    (S + "presets = []\n", "'presets' is an empty list"),
    (S + "presets = [1]\n", "'presets' must be str"),
    (S + 'presets = ["draft", "fnal"]\n', "unknown preset 'fnal'; did you mean 'final'?"),
    (S + 'preset = "draft"\npresets = ["final"]\n', "give 'presets' or 'preset', not both"),
    (S + 'thresholds = ["x"]\n', "'thresholds' must be int or float"),
    (S + "thresholds = [-1.0]\n", "threshold must be positive"),
    (S + "thresholds = [0]\n", "threshold must be positive"),
    (S + "thresholds = [nan]\n", "threshold must be a finite number"),
    (S + "threshold = true\n", "'thresholds' must be int or float"),
    (S + "seeds = [1.5]\n", "'seeds' must be int"),
    (S + "seeds = [-1]\n", "seed must be in [0, 2**32)"),
    (S + f"seeds = [{BIG}]\n", "seed must be in [0, 2**32)"),
    (S + "seeds = []\n", "'seeds' is an empty list"),
    (S + "seed = 1\nseeds = [2]\n", "give 'seeds' or 'seed', not both"),
    (S + "defines = 3\n", "'defines' must be a table"),
    (S + "defines = []\n", "'defines' is an empty list"),
    (S + "defines = [3]\n", "'defines' must be a table"),
    (S + 'defines = {"1x" = "3"}\n', "bad define name '1x'"),
    (S + 'defines = {"a b" = "3"}\n', "bad define name 'a b'"),
    (S + "defines = {width = {start = 1}}\n", "(stop required)"),
    (S + "defines = {width = {stop = 9, by = 2}}\n", "(stop required)"),
    (S + "defines = {width = {start = 1, stop = 9, step = 0}}\n", "(step not 0)"),
    (S + "defines = {width = {start = 1.5, stop = 9}}\n", "must be integers"),
    (S + "defines = {width = {start = 9, stop = 1}}\n", "the range [9, 1, 1] is empty"),
    (S + "defines = {width = []}\n", "define 'width' is an empty list"),
    (S + "defines = {width = [[8]]}\n", "define 'width' must hold strings or numbers"),
    (S + 'defines = {width = ["64", "x4"]}\n', 'could not parse integer value "x4"'),
    (S + O + "defines = {max_depth = 2.5}\n", 'could not parse integer value "2.5"'),
    (S + O + 'defines = {widht = "64"}\n', "-D widht: scene"),
    (S + "config = 3\n", "'config' must be a path string"),
    (S + 'config = "missing.toml"\n', "config file not found"),
    (S + "output = 3\n", "'output' must be a string pattern"),
    (S + 'output = "out/{seed}.png"\n', "must end in .exr"),
    (S + 'output = "out/{sede}.exr"\n', "unknown placeholder '{sede}'; did you mean 'seed'?"),
    (S + 'output = "out/{seed.bit_length}.exr"\n', "a field is a placeholder name"),
    (S + 'output = "out/{scene!s}.exr"\n', "a field is a placeholder name"),
    (S + 'output = "out/{scene[0]}.exr"\n', "a field is a placeholder name"),
    (S + 'output = "out/{}.exr"\n', "a field is a placeholder name"),
    (S + 'output = "out/{0}.exr"\n', "a field is a placeholder name"),
    (S + 'output = "out/{seed:065d}.exr"\n', "bad format spec '065d'"),
    (S + 'output = "out/{threshold:.13f}.exr"\n', "bad format spec '.13f'"),
    (S + 'output = "out/{seed:q}.exr"\n', "bad format spec 'q'"),
    (S + 'output = "out/{scene:d}.exr"\n', "does not fit scene = 'small'"),
    (S + 'output = "out/{seed}}.exr"\n', "has a lone '}'"),
    (S + 'output = "out/{{seed}.exr"\n', "has a lone '}'"),
    (S + 'defines = {w = ".."}\noutput = "out/{w}/{seed}.exr"\n', "outside the folder it names"),
    (S + 'defines = {w = "."}\noutput = "{w}{w}/{seed}.exr"\n', "outside the folder it names"),
    (S + 'seeds = [0, 1]\noutput = "out/same.exr"\n', "two jobs write"),
    (S + "variant = 3\n", "'variant' must be a string"),
    (S + O + 'variant = "cuda_ad_rbg"\n', "unknown Mitsuba variant 'cuda_ad_rbg'"),
    (S + "retries = -1\n", "'retries' must be an integer >= 0"),
    (S + 'retries = "2"\n', "'retries' must be an integer >= 0"),
    (S + "retries = true\n", "'retries' must be an integer >= 0"),
    (S + "summary = 3\n", "'summary' must be a path string"),
    (S + O + 'summary = ""\n', "the summary's path is empty"),
    (S + O + 'summary = "folder"\n', "is a folder: give a .json file name"),
    (S + "sensor = -1\n", "'sensor' must be an integer >= 0"),
    (S + 'sensor = "0"\n', "'sensor' must be an integer >= 0"),
    ("job = 3\n", "'job' must be an array of tables"),
    ("job = []\n", "no [[job]] tables"),
    ("[[job]]\n" + S + '[[job]]\nscenes = ["missing.xml"]\n', "[[job]] #2: scene not found"),
    (S + "max_spp = 0\n", "max_spp must be a whole number of samples"),
    (S + 'max_spp = "8"\n', "'max_spp' must be int"),
    (S + 'unit = "jnd"\n', "unknown unit 'jnd'"),
    (S + "quality = 9.0\nthreshold = 0.2\n", "give quality (a JOD) or threshold, not both"),
    (S + 'adaptive = true\ndenoise = "oidn"\n', "adaptive = true cannot be combined"),
    ("scenes = [\n", "is not valid TOML"),
]


@pytest.mark.parametrize(
    "text, message",
    JOB_CASES,
    ids=[c[0].replace(f"{SCENE}", "S").replace("\n", "; ")[:70] for c in JOB_CASES],
)
def test_a_job_file_is_refused_in_one_line(files, tmp_path, capsys, text, message):
    (tmp_path / "folder").mkdir()
    jobs = tmp_path / "jobs.toml"
    jobs.write_text(text, encoding="utf-8")
    main_error(capsys, ["batch", jobs, "--workers", "0", "-q"], message)
    assert not (tmp_path / "out").exists()


# --- the Python API ---------------------------------------------------------------------------

IMG = np.full((16, 16, 3), 0.5, np.float32)
LUM = np.full((16, 16), 50.0)


def _render(**kwargs):
    return lambda: progressive.render(str(SCENE), progress=False, **kwargs)


def _distance(a=LUM, b=LUM, **kwargs):
    if "ppd" not in kwargs:
        kwargs.setdefault("fov_deg", 35.0)
    return lambda: mc.distance(a, b, **kwargs)


def _with(values, index, value):
    """A copy of ``values`` with one element changed."""
    out = np.array(values, copy=True)
    out[index] = value
    return out


def _job(**spec):
    return lambda: batch.expand_jobs({"scenes": [str(SCENE)], **spec}, base_dir=DATA)


def _run_batch(**kwargs):
    jobs = batch.expand_jobs(
        {"scenes": [str(SCENE)], "output": "o/{seed}.exr"}, base_dir="/nonexistent-base"
    )
    return lambda: batch.run_batch(jobs, progress=False, **kwargs)


API_CASES = [
    # progressive.render
    ("render seed str", _render(seed="x"), TypeError, "seed must be an integer"),
    ("render seed float", _render(seed=2.5), TypeError, "seed must be an integer"),
    ("render seed bool", _render(seed=True), TypeError, "seed must be an integer"),
    ("render seed negative", _render(seed=-1), ValueError, "seed must be in"),
    (
        "render progress str",
        lambda: progressive.render(str(SCENE), progress="yes"),
        TypeError,
        "progress must be True, False or a callable",
    ),
    ("render defines tuple", _render(defines=("width=3",)), TypeError, "defines must be a dict"),
    ("render defines str", _render(defines="width=3"), TypeError, "defines must be a dict"),
    (
        "render defines bad name",
        _render(defines={"1x": 3}),
        ValueError,
        "defines: bad parameter name '1x'",
    ),
    (
        "render defines non-str key",
        _render(defines={3: 3}),
        ValueError,
        "defines: bad parameter name 3",
    ),
    (
        "render defines nested",
        _render(defines={"width": [3]}),
        TypeError,
        "defines: width must be a string or a number",
    ),
    (
        "render defines None value",
        _render(defines={"width": None}),
        TypeError,
        "defines: width must be a string or a number",
    ),
    (
        "render stop_event int",
        _render(stop_event=1),
        TypeError,
        "stop_event must be a threading.Event",
    ),
    (
        "render stop_event lock",
        _render(stop_event=threading.Lock()),
        TypeError,
        "stop_event must be a threading.Event",
    ),
    (
        "render threshold str",
        _render(threshold="0.1"),
        ValueError,
        "'threshold' must be float, got '0.1'",
    ),
    ("render max_spp str", _render(max_spp="8"), ValueError, "'max_spp' must be int"),
    (
        "render max_spp huge",
        _render(max_spp=2**63 - 1),
        ValueError,
        "max_spp must be a whole number of samples",
    ),
    (
        "render unknown keyword",
        _render(max_sp=8),
        ValueError,
        "unknown key 'max_sp'; did you mean 'max_spp'?",
    ),
    (
        "render both time limits",
        _render(time_limit=1.0, time_limit_s=2.0),
        TypeError,
        "give time_limit or time_limit_s, not both",
    ),
    ("render preset unknown", _render(preset="fianl"), ValueError, "unknown preset 'fianl'"),
    (
        "render config missing",
        _render(config="/nonexistent/c.toml"),
        FileNotFoundError,
        "config file not found",
    ),
    (
        "render scene int",
        lambda: progressive.render(42, progress=False),
        TypeError,
        "scene must be a mitsuba.Scene, an XML path or a scene dict",
    ),
    (
        "render scene missing",
        lambda: progressive.render("/nonexistent.xml", progress=False),
        FileNotFoundError,
        "scene file not found",
    ),
    (
        "render scene dict bad",
        lambda: progressive.render({"type": "scene", "x": {"type": "no"}}, progress=False),
        ValueError,
        "could not load scene dict",
    ),
    ("render sensor str", _render(sensor="0"), TypeError, "sensor must be an index"),
    ("render sensor out of range", _render(sensor=3), ValueError, "sensor index 3 out of range"),
    ("render variant int", _render(variant=3), TypeError, "variant must be a string"),
    (
        "render variant unknown",
        _render(variant="sclar_rgb"),
        ValueError,
        "unknown Mitsuba variant 'sclar_rgb'",
    ),
    (
        "render quality and threshold",
        _render(quality=9.0, threshold=0.1),
        ValueError,
        "give quality (a JOD) or threshold, not both",
    ),
    (
        "render adaptive and denoise",
        _render(adaptive=True, denoise="oidn"),
        ValueError,
        "adaptive = true cannot be combined",
    ),
    # Settings
    (
        "Settings unknown field",
        lambda: progressive.Settings(max_sp=3),
        TypeError,
        "unexpected keyword argument 'max_sp'",
    ),
    (
        "Settings threshold str",
        lambda: progressive.Settings(threshold="x"),
        ValueError,
        "'threshold' must be float",
    ),
    (
        "Settings min_spp float",
        lambda: progressive.Settings(min_spp=2.5),
        ValueError,
        "'min_spp' must be int",
    ),
    (
        "Settings max_spp bool",
        lambda: progressive.Settings(max_spp=True),
        ValueError,
        "'max_spp' must be int",
    ),
    (
        "Settings adaptive int",
        lambda: progressive.Settings(adaptive=1),
        ValueError,
        "'adaptive' must be true or false",
    ),
    (
        "Settings ppd nan",
        lambda: progressive.Settings(ppd=math.nan),
        ValueError,
        "ppd must be a finite number",
    ),
    (
        "Settings fov 720",
        lambda: progressive.Settings(fov_deg=720.0),
        ValueError,
        "fov_deg must be 0",
    ),
    (
        "Settings tile 2",
        lambda: progressive.Settings(tile_px=2),
        ValueError,
        "tile_px must be at least 4",
    ),
    (
        "Settings region_min_spp 0",
        lambda: progressive.Settings(region_min_spp=0),
        ValueError,
        "region_min_spp must be",
    ),
    (
        "Settings increment 2**32",
        lambda: progressive.Settings(increment_spp=BIG),
        ValueError,
        "increment_spp must be a whole number of samples",
    ),
    (
        "Settings model fft2",
        lambda: progressive.Settings(model="fft2"),
        ValueError,
        "unknown model 'fft2'",
    ),
    (
        "Settings csf unknown",
        lambda: progressive.Settings(csf="nope"),
        ValueError,
        "unknown CSF 'nope'",
    ),
    (
        "Settings.replace unknown",
        lambda: progressive.Settings().replace(thresold=0.1),
        ValueError,
        "unknown key 'thresold'; did you mean 'threshold'?",
    ),
    (
        "Settings.replace min>max",
        lambda: progressive.Settings().replace(min_spp=9000),
        ValueError,
        "min_spp (9000) is larger than max_spp (4096)",
    ),
    # measure_error
    (
        "measure_error settings dict",
        lambda: progressive.measure_error(IMG, IMG, settings={}),
        TypeError,
        "settings must be a progressive.Settings",
    ),
    (
        "measure_error clip str",
        lambda: progressive.measure_error(
            IMG, IMG, settings=progressive.Settings(), clip_negative="yes"
        ),
        TypeError,
        "clip_negative must be True or False",
    ),
    (
        "measure_error NaN image",
        lambda: progressive.measure_error(
            _with(IMG, (0, 0, 0), np.nan), IMG, settings=progressive.Settings()
        ),
        ValueError,
        "NaN",
    ),
    (
        "measure_error shapes",
        lambda: progressive.measure_error(
            IMG, np.full((16, 24, 3), 0.5, np.float32), settings=progressive.Settings()
        ),
        ValueError,
        "differ",
    ),
    (
        "measure_error life-size without fov",
        lambda: progressive.measure_error(
            IMG, IMG, settings=progressive.Settings(viewing="life-size")
        ),
        ValueError,
        "settings.fov_deg is 0",
    ),
    (
        "measure_error negative reference relative",
        lambda: progressive.measure_error(
            IMG,
            _with(IMG, (1, 1, 1), -1.0),
            settings=progressive.Settings(unit="relative", threshold=0.1),
        ),
        ValueError,
        "reference has 1 negative values",
    ),
    # metric_core.distance and friends
    (
        "distance no geometry",
        lambda: mc.distance(LUM, LUM),
        ValueError,
        "give exactly one of fov_deg",
    ),
    (
        "distance both geometries",
        _distance(ppd=60.0, fov_deg=35.0),
        ValueError,
        "give exactly one of fov_deg",
    ),
    ("distance ppd zero", _distance(ppd=0.0), ValueError, "ppd must be a positive finite"),
    ("distance ppd negative", _distance(ppd=-1.0), ValueError, "ppd must be a positive finite"),
    ("distance ppd nan", _distance(ppd=math.nan), ValueError, "ppd must be a positive finite"),
    ("distance ppd inf", _distance(ppd=math.inf), ValueError, "ppd must be a positive finite"),
    ("distance ppd list", _distance(ppd=[60]), TypeError, "ppd must be a number"),
    ("distance ppd None-like str", _distance(ppd="none"), TypeError, "ppd must be a number"),
    ("distance fov 400", _distance(fov_deg=400.0), ValueError, "fov_deg must be below 360"),
    ("distance fov zero", _distance(fov_deg=0.0), ValueError, "fov_deg must be a positive"),
    ("distance fov str", _distance(fov_deg="35"), TypeError, "fov_deg must be a number"),
    ("distance model unknown", _distance(model="modle3"), ValueError, "unknown model 'modle3'"),
    ("distance model int", _distance(model=3), TypeError, "model must be a name"),
    ("distance csf unknown", _distance(csf="dally"), ValueError, "unknown CSF 'dally'"),
    (
        "distance boundary unknown",
        _distance(boundary="wrap"),
        ValueError,
        "unknown boundary 'wrap'",
    ),
    (
        "distance luminance_scale zero",
        _distance(luminance_scale=0.0),
        ValueError,
        "luminance_scale must be a positive",
    ),
    (
        "distance luminance_scale str",
        _distance(luminance_scale="1"),
        TypeError,
        "luminance_scale must be a number",
    ),
    (
        "distance adaptation negative",
        _distance(adaptation_cd_m2=-5.0),
        ValueError,
        "adaptation_cd_m2 must be a positive",
    ),
    (
        "distance shapes",
        _distance(LUM, np.full((16, 20), 50.0)),
        ValueError,
        "images differ in shape",
    ),
    (
        "distance integer",
        _distance(np.full((16, 16), 50, np.uint8)),
        TypeError,
        "integer dtype uint8 with no stated range",
    ),
    ("distance bool", _distance(np.ones((16, 16), bool)), TypeError, "integer dtype bool"),
    ("distance complex", _distance(np.ones((16, 16), complex)), TypeError, "pass a float array"),
    ("distance strings", _distance(np.full((16, 16), "a")), TypeError, "pass a float array"),
    ("distance 1-D", _distance(np.ones(64)), ValueError, "is 1-D"),
    ("distance 4-D", _distance(np.ones((2, 16, 16, 3))), ValueError, "is 4-D"),
    ("distance 2 channels", _distance(np.ones((16, 16, 2))), ValueError, "has 2 channels"),
    ("distance tiny", _distance(np.ones((4, 16))), ValueError, "must be at least 8x8"),
    (
        "distance NaN",
        _distance(_with(LUM, (2, 3), np.nan)),
        ValueError,
        "has 1 NaN/Inf values (first at row 2, column 3)",
    ),
    (
        "distance inf",
        _distance(LUM, _with(LUM, (0, 1), np.inf)),
        ValueError,
        "test has 1 NaN/Inf values",
    ),
    (
        "distance negative",
        _distance(_with(LUM, (5, 5), -3.0)),
        ValueError,
        "negative values (first at row 5, column 5",
    ),
    (
        "distance black model3",
        _distance(np.zeros((16, 16)), model="model1"),
        ValueError,
        "zero mean luminance",
    ),
    (
        "prepare fov str",
        lambda: mc.prepare(LUM, fov_deg="40"),
        TypeError,
        "fov_deg must be a number",
    ),
    (
        "prepare_visibility ppd str",
        lambda: mc.prepare_visibility(IMG, ppd="60"),
        TypeError,
        "ppd must be a number",
    ),
    ("compare arrays", lambda: mc.compare(LUM, LUM), TypeError, "a is a ndarray"),
    ("compare list", lambda: mc.compare([1], [1]), TypeError, "a is a list"),
    (
        "compare one prepared",
        lambda: mc.compare(mc.prepare(LUM, fov_deg=35.0), LUM),
        TypeError,
        "b is a ndarray",
    ),
    (
        "relative_error arrays",
        lambda: mc.relative_error(LUM, LUM),
        TypeError,
        "current is a ndarray",
    ),
    (
        "difference_energy arrays",
        lambda: mc.difference_energy(LUM, LUM),
        TypeError,
        "a is a ndarray",
    ),
    (
        "error_map_prepared arrays",
        lambda: mc.error_map_prepared(LUM, LUM),
        TypeError,
        "a is a ndarray",
    ),
    (
        "relative_tile_error arrays",
        lambda: mc.relative_tile_error(LUM, LUM, tile_px=4),
        TypeError,
        "a is a ndarray",
    ),
    (
        "visible_error arrays",
        lambda: mc.visible_error(LUM, LUM),
        TypeError,
        "pass two frames made by metric_core.prepare_visibility",
    ),
    (
        "compare mixed models",
        lambda: mc.compare(
            mc.prepare(LUM, fov_deg=35.0), mc.prepare(LUM, fov_deg=35.0, model="model1")
        ),
        ValueError,
        "prepared images come from models",
    ),
    (
        "pool_tiles zero",
        lambda: mc.pool_tiles(LUM, tile_px=0),
        ValueError,
        "tile_px must be a positive integer",
    ),
    (
        "pool_tiles float",
        lambda: mc.pool_tiles(LUM, tile_px=2.5),
        ValueError,
        "tile_px must be a positive integer",
    ),
    (
        "pool_tiles bool",
        lambda: mc.pool_tiles(LUM, tile_px=True),
        ValueError,
        "tile_px must be a positive integer",
    ),
    (
        "pool_tiles 3-D",
        lambda: mc.pool_tiles(IMG, tile_px=4),
        ValueError,
        "pool_tiles takes a 2-D map",
    ),
    ("luminance 1-D", lambda: mc.luminance(np.ones(8)), ValueError, "1-D"),
    (
        "read_image missing",
        lambda: mc.read_image("/nonexistent/x.exr"),
        FileNotFoundError,
        "image file not found",
    ),
    (
        "read_image unsupported",
        lambda: mc.read_image(__file__),
        ValueError,
        "unsupported image format '.py'",
    ),
    (
        "write_exr png name",
        lambda: mc.write_exr("/nonexistent/x.png", IMG),
        ValueError,
        "must end in .exr",
    ),
    (
        "write_exr 4-D",
        lambda: mc.write_exr("/nonexistent/x.exr", np.ones((1, 8, 8, 3))),
        ValueError,
        "cannot write a 4-D array",
    ),
    (
        "write_exr missing folder",
        lambda: mc.write_exr("/nonexistent/x.exr", IMG),
        FileNotFoundError,
        "output folder does not exist",
    ),
    (
        "write_map_png vmin nan",
        lambda: mc.write_map_png("/nonexistent/m.png", LUM, vmin=math.nan),
        ValueError,
        "vmin must be a finite number",
    ),
    (
        "write_map_png vmax str",
        lambda: mc.write_map_png("/nonexistent/m.png", LUM, vmax="1"),
        ValueError,
        "vmax must be a finite number",
    ),
    (
        "write_map_png scale 0",
        lambda: mc.write_map_png("/nonexistent/m.png", LUM, scale_px=0),
        ValueError,
        "scale_px must be a positive integer",
    ),
    (
        "write_map_png scale float",
        lambda: mc.write_map_png("/nonexistent/m.png", LUM, scale_px=1.5),
        ValueError,
        "scale_px must be a positive integer",
    ),
    (
        "write_map_png scale huge",
        lambda: mc.write_map_png("/nonexistent/m.png", LUM, scale_px=10**5),
        ValueError,
        "lower scale_px",
    ),
    (
        "write_map_png empty",
        lambda: mc.write_map_png("/nonexistent/m.png", np.ones((0, 4))),
        ValueError,
        "the map is empty",
    ),
    (
        "write_map_png 1-D",
        lambda: mc.write_map_png("/nonexistent/m.png", np.ones(4)),
        ValueError,
        "a map must be 2-D",
    ),
    # batch
    (
        "run_batch no jobs",
        lambda: batch.run_batch([], progress=False),
        ValueError,
        "no jobs to run",
    ),
    (
        "run_batch strings",
        lambda: batch.run_batch(["a.xml"], progress=False),
        TypeError,
        "jobs must be progressive.batch.Job objects",
    ),
    (
        "run_batch bad define value",
        lambda: batch.run_batch(
            batch.jobs_from_scenes([str(SCENE)], defines={"width": "wide"}), progress=False
        ),
        ValueError,
        'could not parse integer value "wide"',
    ),
    ("run_batch retries -1", _run_batch(retries=-1), ValueError, "retries must be an integer"),
    ("run_batch retries str", _run_batch(retries="2"), ValueError, "retries must be an integer"),
    ("run_batch workers bool", _run_batch(workers=True), TypeError, "workers must be an integer"),
    ("run_batch workers float", _run_batch(workers=2.0), TypeError, "workers must be an integer"),
    (
        "run_batch threads 0",
        _run_batch(threads_per_worker=0),
        ValueError,
        "--threads-per-worker must be at least 1",
    ),
    (
        "run_batch scheduler host:port",
        _run_batch(scheduler="h:8786"),
        ValueError,
        "bad scheduler address",
    ),
    ("run_batch scheduler int", _run_batch(scheduler=8786), ValueError, "bad scheduler address"),
    (
        "run_batch scheduler with workers 0",
        _run_batch(scheduler="tcp://h:1", workers=0),
        ValueError,
        "--workers 0 runs the jobs in this process",
    ),
    (
        "run_batch summary empty",
        _run_batch(summary_path=""),
        ValueError,
        "the summary's path is empty",
    ),
    ("run_batch summary int", _run_batch(summary_path=3), TypeError, "summary_path must be a path"),
    (
        "run_batch stop_event str",
        _run_batch(stop_event="stop"),
        TypeError,
        "stop_event must be a threading.Event",
    ),
    (
        "run_batch abandon_event int",
        _run_batch(abandon_event=1),
        TypeError,
        "abandon_event must be a threading.Event",
    ),
    (
        "run_batch missing job file",
        lambda: batch.run_batch("/nonexistent/jobs.toml"),
        FileNotFoundError,
        "job file not found",
    ),
    ("jobs_from_scenes none", lambda: batch.jobs_from_scenes([]), ValueError, "no scenes given"),
    (
        "jobs_from_scenes missing",
        lambda: batch.jobs_from_scenes(["/nonexistent.xml"]),
        FileNotFoundError,
        "scene not found",
    ),
    (
        "expand_jobs attribute field",
        _job(output="o/{index.real}.exr"),
        ValueError,
        "a field is a placeholder name",
    ),
    (
        "expand_jobs wide field",
        _job(output="o/{index:>100}.exr"),
        ValueError,
        "bad format spec '>100'",
    ),
    (
        "expand_jobs conversion",
        _job(output="o/{preset!a}.exr"),
        ValueError,
        "a field is a placeholder name",
    ),
    ("expand_jobs empty output", _job(output=""), ValueError, "the output pattern is empty"),
    ("expand_jobs blank output", _job(output="  "), ValueError, "the output pattern is empty"),
    ("expand_jobs unknown key", _job(treshold=0.1), ValueError, "unknown key 'treshold'"),
    (
        "load_jobs folder",
        lambda: batch.load_jobs(DATA),
        IsADirectoryError,
        "is a folder: give a TOML file",
    ),
    # the loop and the adapter
    (
        "loop.run settings None",
        lambda: loop.run(_fake(), None),
        TypeError,
        "settings must be a progressive.Settings",
    ),
    (
        "loop.run stop_event str",
        lambda: loop.run(_fake(), progressive.Settings(fov_deg=40.0), stop_event="x"),
        TypeError,
        "stop_event must be a threading.Event",
    ),
    (
        "loop.run seed float",
        lambda: loop.run(_fake(), progressive.Settings(), seed=0.5),
        TypeError,
        "seed must be an integer",
    ),
    (
        "parse_defines no =",
        lambda: parse_defines(["width"]),
        ValueError,
        "bad -D 'width': expected key=value",
    ),
    ("parse_defines int", lambda: parse_defines([3]), ValueError, "bad -D 3"),
    ("parse_defines bad key", lambda: parse_defines(["a-b=3"]), ValueError, "bad -D 'a-b=3'"),
]


def _fake():
    from fake_renderer import FakeRenderer

    return FakeRenderer(np.full((16, 16, 3), 0.5), sigma=0.1)


@pytest.mark.parametrize(
    "call, kind, message", [c[1:] for c in API_CASES], ids=[c[0] for c in API_CASES]
)
def test_the_api_raises_naming_the_argument(call, kind, message):
    with pytest.raises(kind, match=_literal(message)):
        call()


def test_the_table_is_the_size_it_says():
    ids = (
        [_cli_id(c) + repr(c) for c in CLI_CASES]
        + [c[0] for c in CONFIG_CASES]
        + [c[0] for c in JOB_CASES]
        + [c[0] for c in API_CASES]
    )
    assert len(ids) == len(set(ids))  # every row is a distinct input
    assert len(ids) >= 300, len(ids)
