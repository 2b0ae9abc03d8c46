"""Bad inputs a demanding user found getting through, each now one clear line before rendering.

Each test here failed on the code before its fix (a traceback, a silent fallback, an exit 0, a
render before the refusal, two lines). The commands run in this process
(``progressive.cli.main``): refusals happen before Mitsuba loads, or right after the scene does,
so they cost milliseconds. The real-fault batch cases (a worker killed) are in
``test_batch_faults.py``; the table of every kind of bad input in ``test_bad_input_table.py``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from bad_files import corrupt_png, image_pair
from cli_errors import main_error

import metric_core as mc
import progressive
from progressive import batch

SCENE = Path(__file__).parent / "data" / "small.xml"


def _scene_with(tmp_path: Path, old: str, new: str, default: str) -> Path:
    """The small scene with ``old`` replaced by a ``$parameter`` (``default`` declares it)."""
    text = SCENE.read_text().replace(old, new)
    text = text.replace('<default name="width"', f'{default}\n    <default name="width"', 1)
    path = tmp_path / "scene.xml"
    path.write_text(text)
    return path


def _files(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob("*") if p.is_file())


# --- the film, the sensor ---------------------------------------------------------------------


def test_a_tile_larger_than_the_film_is_clamped_and_said(tmp_path, capsys):
    # It was a 38-line ArrayMemoryError (74.5 GiB for the padded tile map).
    from progressive import cli

    out = tmp_path / "t.exr"
    code = cli.main(
        [
            "render",
            str(SCENE),
            "--adaptive",
            "--tile",
            "100000",
            "--max-spp",
            "8",
            "-o",
            str(out),
            "-q",
        ]
    )
    err = capsys.readouterr().err
    assert code == 0, err
    assert "Traceback" not in err
    note = (
        "tile_px 100000 is larger than the film (48 x 32 pixels): clamped to 48, so the "
        "whole frame is one region"
    )
    warnings = [ln for ln in err.splitlines() if "warning:" in ln]
    assert len(warnings) == 1 and note in warnings[0]
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["settings"]["tile_px"] == 48 and any(note in n for n in meta["notes"])


def test_pool_tiles_never_pads_to_the_tile():
    values = np.arange(12.0).reshape(3, 4)
    assert mc.pool_tiles(values, tile_px=10**9).tolist() == [[values.mean()]]
    # By hand: columns 0-2 hold 0 1 2 4 5 6 8 9 10 (mean 5), column 3 holds 3 7 11 (mean 7).
    np.testing.assert_allclose(mc.pool_tiles(values, tile_px=3), [[5.0, 7.0]])


@pytest.mark.parametrize("value", ["nan", "-nan"])
def test_a_nan_field_of_view_is_refused_before_rendering(tmp_path, capsys, value):
    # Mitsuba loads fov = nan and renders a black frame, which stopped as "8 spp, max_spp"
    # with exit code 0.
    scene = _scene_with(
        tmp_path,
        'name="fov" value="40"',
        'name="fov" value="$fov"',
        '<default name="fov" value="40"/>',
    )
    out = tmp_path / "out" / "n.exr"
    main_error(
        capsys,
        ["render", scene, "-D", f"fov={value}", "-o", out, "-q"],
        "the sensor's x_fov is nan",
    )
    assert not out.parent.exists() or not _files(out.parent)
    with pytest.raises(ValueError, match="the sensor's x_fov is nan"):
        progressive.render(str(scene), defines={"fov": value}, progress=False)


def test_a_nan_sensor_transform_is_refused():
    from progressive import mitsuba as adapter

    mi = adapter.mitsuba_module()
    scene = adapter.default_scene_dict(16)
    scene["sensor"]["to_world"] = (
        mi.ScalarTransform4f().translate([float("nan"), 0, 0]) @ scene["sensor"]["to_world"]
    )
    with pytest.raises(ValueError, match="the sensor's to_world is not finite"):
        progressive.render(scene, progress=False, max_spp=4)


# --- the batch's summary, before any job ------------------------------------------------------


def test_a_summary_where_no_file_can_be_made_is_refused_first(tmp_path, capsys):
    # Root's os.access says yes to /proc: the jobs rendered, then the summary failed.
    out = f"{tmp_path}/out/{{seed}}.exr"
    main_error(
        capsys,
        ["batch", SCENE, "-o", out, "--summary", "/proc/x.json", "--workers", "0", "-q"],
        "the summary cannot be written to /proc/x.json",
    )
    jobs = tmp_path / "jobs.toml"
    jobs.write_text(
        f'scenes = ["{SCENE}"]\noutput = "out/{{seed}}.exr"\nsummary = "/proc/x.json"\n'
    )
    main_error(capsys, ["batch", jobs, "--workers", "0", "-q"], "the summary cannot be written")
    assert not (tmp_path / "out").exists()


def test_an_output_where_no_file_can_be_made_is_refused_first(tmp_path, capsys):
    main_error(
        capsys,
        ["render", SCENE, "-o", "/proc/x.exr", "-q"],
        "output /proc/x.exr cannot be written: cannot create files in /proc",
    )


# --- compare --like ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    return image_pair(tmp_path_factory.mktemp("pair"))


def test_like_with_the_sidecar_of_another_render_is_refused(pair, tmp_path, capsys):
    # It took the other render's settings and printed a number, exit 0.
    a, b = pair
    other = tmp_path / "other.json"
    settings = progressive.Settings().as_dict()
    other.write_text(json.dumps({"output": str(tmp_path / "other.exr"), "settings": settings}))
    main_error(
        capsys,
        ["compare", a, b, "--like", other],
        f"--like {other} is the sidecar of {tmp_path / 'other.exr'}, neither {a} nor {b}",
    )


def test_like_takes_the_image_beside_its_sidecar(pair, tmp_path, capsys):
    from progressive import cli

    a, b = pair
    render = tmp_path / "r.exr"
    render.write_bytes(a.read_bytes())
    # A sidecar written elsewhere names its output relative to where the render ran.
    sidecar = {"output": "elsewhere/r.exr", "settings": progressive.Settings().as_dict()}
    render.with_suffix(".json").write_text(json.dumps(sidecar))
    capsys.readouterr()
    assert (
        cli.main(
            ["compare", str(b), str(render), "--like", str(render.with_suffix(".json")), "--json"]
        )
        == 0
    )
    report = json.loads(capsys.readouterr().out)
    assert report["image"] == str(render) and report["reference"] == str(b)


# --- a corrupt PNG: one line, libpng's own line held back ---------------------------------------


def test_a_corrupt_png_is_one_line(pair, tmp_path, capfd):
    # libpng printed "libpng error: IDAT: incorrect header check" to fd 2 before our line.
    bad = corrupt_png(tmp_path / "bad.png")
    line = main_error(capfd, ["compare", bad, pair[0], "--fov", "40"], f"cannot read {bad}")
    assert "incorrect header check" in line
    with pytest.raises(ValueError, match="cannot read .*incorrect header check"):
        mc.read_image(bad)
    assert "libpng" not in capfd.readouterr().err


# --- Python API misuse: a TypeError or ValueError naming the argument ---------------------------


def test_api_arguments_that_ended_in_attribute_errors():
    with pytest.raises(TypeError, match="defines must be a dict .* got list .*parse_defines"):
        progressive.render(str(SCENE), defines=["width=3"], progress=False)
    with pytest.raises(TypeError, match="stop_event must be a threading.Event .* got 'x'"):
        progressive.render(str(SCENE), stop_event="x", progress=False)
    image = np.ones((16, 16))
    with pytest.raises(TypeError, match="a is a ndarray, not a prepared image.*distance"):
        mc.compare(image, image)
    with pytest.raises(TypeError, match="current is a ndarray, not a prepared image"):
        mc.relative_error(image, image)


def test_api_values_that_were_accepted_silently(tmp_path):
    image = np.ones((16, 16))
    with pytest.raises(TypeError, match="ppd must be a number, got '60'"):
        mc.distance(image, image, ppd="60")
    with pytest.raises(TypeError, match="fov_deg must be a number, got True"):
        mc.distance(image, image, fov_deg=True)
    settings = progressive.Settings()
    rgb = np.full((16, 16, 3), 0.5, np.float32)
    undershoot = rgb.copy()
    undershoot[2, 3, 1] = -0.25
    with pytest.raises(
        ValueError,
        match=r"image has 1 negative values \(first at row 2, column "
        r"3, value -0.25\).*clip_negative=True",
    ):
        progressive.measure_error(undershoot, rgb, settings=settings)
    with pytest.raises(ValueError, match="reference has 1 negative values"):
        progressive.measure_error(rgb, undershoot, settings=settings)
    clipped = progressive.measure_error(undershoot, rgb, settings=settings, clip_negative=True)
    assert clipped == progressive.measure_error(np.maximum(undershoot, 0), rgb, settings=settings)
    with pytest.raises(ValueError, match="no finite value"):
        mc.write_map_png(tmp_path / "m.png", np.full((4, 4), np.nan))
    with pytest.raises(ValueError, match=r"vmin \(2\) is above vmax \(1\)"):
        mc.write_map_png(tmp_path / "m.png", np.ones((4, 4)), vmin=2.0, vmax=1.0)
    assert not list(tmp_path.iterdir())


# --- job files are data -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "pattern, message",
    [
        ("o/{scene.__class__}.exr", "a field is a placeholder name"),
        ("o/{seed!r}.exr", "a field is a placeholder name"),
        ("o/{seed[0]}.exr", "a field is a placeholder name"),
        ("o/{seed:>99999}.exr", "has a bad format spec '>99999'"),
        ("o/{seed:.99}.exr", "has a bad format spec '.99'"),
        ("o/{seed:{seed}}.exr", "lone '{'"),
    ],
)
def test_output_patterns_reach_no_attribute_and_no_huge_width(tmp_path, capsys, pattern, message):
    # str.format wrote o/<class 'str'>.exr, and {seed:>99999} made a 100 KB error line.
    jobs = tmp_path / "jobs.toml"
    jobs.write_text(f'scenes = ["{SCENE}"]\noutput = "{pattern}"\n')
    line = main_error(capsys, ["batch", jobs, "--workers", "0", "-q"], message)
    assert len(line) < 400
    assert not list(tmp_path.glob("o*"))


def test_format_specs_within_bounds_still_work(tmp_path):
    (job,) = batch.jobs_from_scenes(
        [str(SCENE)], seeds=[7], output="o/{seed:03d}-{scene}.exr", base_dir=tmp_path
    )
    assert job.output == str(tmp_path / "o" / "007-small.exr")


@pytest.mark.parametrize("value", ["../../x", "../..", "a/../../b", "..\\..\\x", "/etc/x"])
def test_define_values_cannot_move_outputs_out_of_the_patterns_folder(tmp_path, value):
    jobs = batch.jobs_from_scenes(
        [str(SCENE)], defines={"w": value}, output="runs/{w}/{seed}.exr", base_dir=tmp_path
    )
    for job in jobs:
        assert Path(job.output).is_relative_to(tmp_path / "runs"), job.output
    from progressive.batch.results import _summary_path

    assert _summary_path(jobs, None).is_relative_to(tmp_path / "runs")
    tagged = batch.jobs_from_scenes(
        [str(SCENE)], defines={"w": value}, output="runs/{defines}.exr", base_dir=tmp_path
    )
    assert Path(tagged[0].output).parent == tmp_path / "runs"


def test_a_value_of_dots_alone_is_refused(tmp_path):
    with pytest.raises(ValueError, match="outside the folder it names"):
        batch.jobs_from_scenes(
            [str(SCENE)], defines={"w": ".."}, output="runs/{w}/{seed}.exr", base_dir=tmp_path
        )


# --- smaller, same rule -----------------------------------------------------------------------


def test_empty_outputs_are_refused(tmp_path, capsys):
    main_error(capsys, ["render", SCENE, "-o", "", "-q"], "-o/--output is empty")
    main_error(
        capsys, ["batch", SCENE, "-o", "", "--workers", "0", "-q"], "the output pattern is empty"
    )
    jobs = tmp_path / "jobs.toml"
    jobs.write_text(f'scenes = ["{SCENE}"]\noutput = ""\n')
    main_error(capsys, ["batch", jobs, "--workers", "0", "-q"], "the output pattern is empty")
    main_error(
        capsys,
        [
            "batch",
            SCENE,
            "--summary",
            "",
            "--workers",
            "0",
            "-q",
            "-o",
            f"{tmp_path}/o/{{seed}}.exr",
        ],
        "the summary's path is empty",
    )
    assert not list(Path.cwd().glob("small.*")) and not (tmp_path / "o").exists()


def test_flags_their_mode_would_ignore_are_refused(tmp_path, capsys):
    out = tmp_path / "o.exr"
    main_error(
        capsys,
        ["render", SCENE, "-o", out, "--aux", "-q"],
        "--aux writes the denoiser's albedo and normal buffers: add --denoise oidn",
    )
    main_error(
        capsys,
        ["render", SCENE, "-o", out, "--tile", "8", "-q"],
        "--tile 8 sets the region size of the adaptive render: add --adaptive",
    )
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize(
    "argv_tail, message",
    [
        (["--max-spp", "99999999999999999999"], "max_spp must be a whole number of samples"),
        (["--min-spp", str(2**32)], "min_spp must be a whole number of samples"),
    ],
)
def test_sample_counts_beyond_32_bits_are_refused(tmp_path, capsys, argv_tail, message):
    main_error(capsys, ["render", SCENE, "-o", tmp_path / "o.exr", "-q", *argv_tail], message)


def test_a_config_files_own_bad_values_are_refused_even_under_a_flag(tmp_path, capsys):
    config = tmp_path / "c.toml"
    config.write_text(f"max_spp = {2**63 - 1}\n")
    main_error(
        capsys,
        ["render", SCENE, "-o", tmp_path / "o.exr", "--config", config, "-q"],
        f"{config}: max_spp must be a whole number of samples",
    )
    config.write_text("max_spp = -1\n")
    main_error(
        capsys,
        ["render", SCENE, "-o", tmp_path / "o.exr", "--config", config, "--max-spp", "64", "-q"],
        f"{config}: max_spp must be",
    )
    with pytest.raises(ValueError, match="max_spp must be"):
        progressive.render(str(SCENE), config=str(config), max_spp=64, progress=False)
    assert not (tmp_path / "o.exr").exists()


def test_a_gpu_variant_without_a_gpu_fails_once_up_front(tmp_path, capsys):
    from progressive import mitsuba as adapter

    adapter.mitsuba_module()
    import drjit as dr

    if dr.has_backend(dr.JitBackend.CUDA):
        pytest.skip("this machine has a CUDA GPU: the variant is usable here")
    jobs = tmp_path / "jobs.toml"
    jobs.write_text(
        f'scenes = ["{SCENE}"]\nseeds = [0, 1, 2]\noutput = "o/{{seed}}.exr"\n'
        f'variant = "cuda_ad_rgb"\n'
    )
    main_error(
        capsys,
        ["batch", jobs, "--workers", "0", "-q"],
        "variant 'cuda_ad_rgb' needs a usable CUDA GPU",
    )
    assert not (tmp_path / "o").exists()
