"""Bit-exactness: same seed, same image, every schedule and filter; resume equals the straight run.

The passes are real Mitsuba renders of small scenes. Where the bits came from when they
differed (6e-8 in the predictive and adaptive schedules): Mitsuba and Dr.Jit add samples into
pixels with float32 atomics, whose order changes with thread timing wherever a pixel's samples
are split between two of Dr.Jit's work blocks. Passes are now rendered as power-of-two native
calls (one block per pixel) and per-pixel passes are summed by numpy in a fixed order; the
tests below fail if either regresses. With a non-box filter, neighbouring pixels' splats raced
too (1e-6); such passes are now traced, then splatted one class of tiles at a time
(:mod:`progressive.mitsuba.splat`). The non-box tests failed before that change (same seed,
sums differing by up to 7e-5; the race is intermittent, so a single pair can agree).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from metric_core import read_image

SMALL = Path(__file__).parent / "data" / "small.xml"
CLI = [sys.executable, "-m", "progressive.cli", "render"]


@pytest.fixture(scope="module")
def renderer():
    from progressive.mitsuba import MitsubaRenderer, select_variant

    select_variant("auto")
    return MitsubaRenderer(str(SMALL))


@pytest.fixture(scope="module")
def wide_renderer():
    # 128 x 96 = 12288 pixels: any spp puts pixels across Dr.Jit's work-block boundaries.
    from progressive.mitsuba import MitsubaRenderer, select_variant

    select_variant("auto")
    return MitsubaRenderer(str(SMALL), defines={"width": "128", "height": "96"})


def _cornell(rfilter: str, width: int = 48, height: int = 32) -> dict:
    from progressive.mitsuba import default_scene_dict

    d = default_scene_dict(resolution=width)
    d["sensor"]["film"]["height"] = height
    d["sensor"]["film"]["rfilter"] = {"type": rfilter}
    return d


@pytest.fixture(scope="module", params=["gaussian", "tent"])
def filtered_renderer(request):
    # Mitsuba's built-in Cornell box at 48 x 32 with a non-box reconstruction filter.
    from progressive.mitsuba import MitsubaRenderer, select_variant

    select_variant("auto")
    return MitsubaRenderer(_cornell(request.param))


def _assert_same_sums(a, b):
    np.testing.assert_array_equal(a.weighted, b.weighted)
    np.testing.assert_array_equal(a.weight, b.weight)


@pytest.mark.parametrize("spp", [8, 13])
def test_a_non_box_pass_is_bit_reproducible(filtered_renderer, spp):
    # Eight runs: before the splat the race showed in most pairs, not in every one (with 3
    # runs, 2 of these 4 cases passed once on the old code; with 8, 0 of 12 did).
    runs = [filtered_renderer.render_pass(spp, 11) for _ in range(8)]
    for other in runs[1:]:
        _assert_same_sums(other, runs[0])
    # The filter spreads weight over neighbours: not a sample count, so this is a real splat.
    assert not np.allclose(runs[0].weight, np.round(runs[0].weight))
    other_seed = filtered_renderer.render_pass(spp, 12)
    assert not np.array_equal(other_seed.weighted, runs[0].weighted)


def test_a_non_box_pass_with_an_odd_frame_and_many_samples_is_bit_reproducible():
    # 97 x 61 pixels at 64 spp: partial tiles at the edges, 64-lane slots, several Dr.Jit work
    # blocks per kernel (a layout padded to the thread count, not twice it, failed here).
    from progressive.mitsuba import MitsubaRenderer, select_variant

    select_variant("auto")
    r = MitsubaRenderer(_cornell("gaussian", 97, 61))
    a, b = r.render_pass(64, 3), r.render_pass(64, 3)
    _assert_same_sums(a, b)


@pytest.mark.slow
def test_a_non_box_pass_on_a_large_frame_is_bit_reproducible():
    # 520 x 512 pixels x 4 channels is past Dr.Jit's 2^20-entry threshold for per-thread copies
    # of a scatter target (ReduceMode.Expand): here the adds go straight into the block.
    from progressive.mitsuba import MitsubaRenderer, select_variant

    select_variant("auto")
    r = MitsubaRenderer(_cornell("gaussian", 520, 512))
    a, b = r.render_pass(1, 2), r.render_pass(1, 2)
    _assert_same_sums(a, b)


_PASS_SCRIPT = """
import sys
import numpy as np
from progressive.mitsuba import MitsubaRenderer, default_scene_dict, select_variant
select_variant("auto")
d = default_scene_dict(resolution=48)
d["sensor"]["film"]["height"] = 32
d["sensor"]["film"]["rfilter"] = {"type": "gaussian"}
r = MitsubaRenderer(d)
a, b = r.render_pass(8, 11), r.render_pass(13, 11)
np.savez(sys.argv[1], weighted8=a.weighted, weight8=a.weight, weighted=b.weighted,
         weight=b.weight)
"""


def test_a_non_box_pass_is_the_same_in_another_process(tmp_path):
    from progressive.mitsuba import MitsubaRenderer, select_variant

    outs = [tmp_path / f"pass{i}.npz" for i in range(2)]
    for out in outs:
        proc = subprocess.run(
            [sys.executable, "-c", _PASS_SCRIPT, str(out)],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert proc.returncode == 0, proc.stderr
    a, b = (np.load(out) for out in outs)
    for key in ("weighted8", "weight8", "weighted", "weight"):  # 8 and 13 spp
        np.testing.assert_array_equal(a[key], b[key])
    select_variant("auto")
    here = MitsubaRenderer(_cornell("gaussian"))
    eight, thirteen = here.render_pass(8, 11), here.render_pass(13, 11)
    np.testing.assert_array_equal(eight.weighted, a["weighted8"])
    np.testing.assert_array_equal(eight.weight, a["weight8"])
    np.testing.assert_array_equal(thirteen.weighted, a["weighted"])
    np.testing.assert_array_equal(thirteen.weight, a["weight"])


@pytest.mark.parametrize("spp", [1, 5, 37])
def test_a_pass_is_bit_reproducible_for_any_spp(wide_renderer, spp):
    runs = [wide_renderer.render_pass(spp, 11) for _ in range(3)]
    for other in runs[1:]:
        np.testing.assert_array_equal(other.weighted, runs[0].weighted)
        np.testing.assert_array_equal(other.weight, runs[0].weight)
    np.testing.assert_array_equal(runs[0].weight, spp)


@pytest.mark.parametrize("size", [(33, 33), (45, 29)])
def test_a_box_pass_of_an_odd_frame_is_bit_reproducible(size):
    # Pixel counts that Dr.Jit's work blocks do not divide: a native 32-spp call split some
    # pixels' samples between two blocks (its sums differed between runs, by up to 2e-7);
    # such a part is now rendered per pixel.
    from progressive.mitsuba import MitsubaRenderer, select_variant

    select_variant("auto")
    r = MitsubaRenderer(_cornell("box", *size))
    runs = [r.render_pass(32, 3) for _ in range(8)]
    for other in runs[1:]:
        _assert_same_sums(other, runs[0])
    np.testing.assert_array_equal(runs[0].weight, 32)


def test_per_pixel_passes_are_bit_reproducible(wide_renderer):
    n = wide_renderer.width * wide_renderer.height
    rng = np.random.default_rng(3)
    pixels = rng.permutation(n)[: n // 2]
    counts = rng.integers(1, 40, pixels.size)
    runs = [wide_renderer.render_pixels(pixels, counts, 4) for _ in range(3)]
    for other in runs[1:]:
        np.testing.assert_array_equal(other.weighted, runs[0].weighted)
    expected = np.zeros(n)
    expected[pixels] = counts
    np.testing.assert_array_equal(runs[0].weight.ravel(), expected)


def test_a_power_of_two_pass_is_one_native_render(renderer):
    # The split into powers of two leaves power-of-two passes exactly mi.render's.
    from progressive.mitsuba import mitsuba_module

    mi = mitsuba_module()
    ref = np.array(mi.render(renderer.scene, spp=16, seed=7), np.float64)
    np.testing.assert_allclose(renderer.render_pass(16, 7).develop(), ref, rtol=1e-6, atol=1e-7)


def _assert_two_runs_identical(renderer, overrides) -> None:
    from progressive.loop.run import render_renderer

    def once():
        # A threshold no pass reaches: every run goes to the cap through many passes.
        return render_renderer(
            renderer, seed=5, overrides={"threshold": 1e-4, "max_spp": 96, **overrides}
        )

    a, b = once(), once()
    assert len(a.passes) >= 3
    np.testing.assert_array_equal(a.image, b.image)
    assert [p.estimated_error for p in a.passes] == [p.estimated_error for p in b.passes]
    assert (a.spp, a.stop_reason) == (b.spp, b.stop_reason)


@pytest.mark.parametrize(
    "overrides",
    [
        {"schedule": "doubling"},
        {"schedule": "fixed", "increment_spp": 12},
        {"schedule": "predictive"},
        {"adaptive": True, "tile_px": 16},
    ],
    ids=["doubling", "fixed", "predictive", "adaptive"],
)
def test_every_schedule_is_bit_reproducible(renderer, overrides):
    _assert_two_runs_identical(renderer, overrides)


@pytest.mark.parametrize(
    "overrides",
    [
        {"schedule": "doubling"},
        {"schedule": "fixed", "increment_spp": 12},
        {"schedule": "predictive"},
    ],
    ids=["doubling", "fixed", "predictive"],
)
def test_every_schedule_is_bit_reproducible_with_a_gaussian_filter(overrides):
    from progressive.mitsuba import MitsubaRenderer, select_variant

    select_variant("auto")
    _assert_two_runs_identical(MitsubaRenderer(_cornell("gaussian")), overrides)


def test_extra_channels_of_a_non_box_pass_are_bit_reproducible():
    # Alpha and an aov integrator's channels go through the same class-by-class splat.
    from progressive.mitsuba import MitsubaRenderer, select_variant

    select_variant("auto")
    d = _cornell("mitchell")
    d["sensor"]["film"]["pixel_format"] = "rgba"
    d["integrator"] = {"type": "aov", "aovs": "dd:depth", "integrator": {"type": "path"}}
    r = MitsubaRenderer(d)
    a, b = r.render_pass(13, 7), r.render_pass(13, 7)
    _assert_same_sums(a, b)
    np.testing.assert_array_equal(a.extra, b.extra)
    assert r.extra_channels[0] == "A" and "dd.T" in r.extra_channels
    # Alpha is splatted like the colour: its share of the filter weight is that of Mitsuba's
    # own render (about 0.63 in both: the camera also sees the void around the open box).
    native = r.native_pass(16, 7)
    ours_share = a.extra[..., 0].sum() / a.weight.sum()
    assert ours_share == pytest.approx(native.extra[..., 0].sum() / native.weight.sum(), rel=0.01)


@pytest.mark.slow
def test_the_cli_writes_the_same_gaussian_image_twice(tmp_path):
    xml = tmp_path / "small_gaussian.xml"
    xml.write_text(SMALL.read_text().replace('<rfilter type="box"/>', '<rfilter type="gaussian"/>'))
    outs = [tmp_path / f"run{i}.exr" for i in range(2)]
    for out in outs:
        proc = subprocess.run(
            [
                *CLI,
                str(xml),
                "--threshold",
                "1e-4",
                "--max-spp",
                "48",
                "--seed",
                "9",
                "-q",
                "-o",
                str(out),
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert proc.returncode == 0, proc.stderr
    a, b = (read_image(out) for out in outs)
    assert a.shape == (32, 48, 3) and np.isfinite(a).all()
    np.testing.assert_array_equal(a, b)
    metas = [json.loads(out.with_suffix(".json").read_text()) for out in outs]
    assert metas[0]["spp"] == metas[1]["spp"] == 48


def test_a_denoised_gaussian_render_is_bit_reproducible():
    # Features (albedo, normal) come from the same splat path as the colour.
    import progressive

    pytest.importorskip("pyoidn")

    def once():
        return progressive.render(
            _cornell("gaussian"),
            seed=3,
            denoise="oidn",
            max_spp=32,
            threshold=1e-4,
            schedule="predictive",
            progress=False,
        )

    a, b = once(), once()
    assert a.denoise is not None and a.albedo is not None
    np.testing.assert_array_equal(a.image, b.image)
    np.testing.assert_array_equal(a.albedo, b.albedo)
    np.testing.assert_array_equal(a.normal, b.normal)
    assert [p.estimated_error for p in a.passes] == [p.estimated_error for p in b.passes]


@pytest.mark.parametrize("stop_after", [2, 4])
def test_adaptive_resume_equals_the_straight_run(renderer, tmp_path, stop_after):
    # A checkpoint is written after every pass; stopping after pass N leaves exactly what a
    # SIGKILL during pass N + 1 leaves.
    from progressive.loop.run import render_renderer

    overrides = {"threshold": 0.08, "max_spp": 512, "adaptive": True, "tile_px": 16}
    straight = render_renderer(renderer, seed=2, overrides=overrides)
    ckpt = tmp_path / "a.ckpt.npz"
    stop = threading.Event()

    def progress(event):
        if event.pass_index >= stop_after and not event.done:
            stop.set()

    first = render_renderer(
        renderer, seed=2, overrides=overrides, checkpoint=ckpt, stop_event=stop, progress=progress
    )
    assert first.stop_reason == "interrupted" and len(first.passes) == stop_after
    resumed = render_renderer(renderer, seed=2, overrides=overrides, checkpoint=ckpt, resume=True)
    assert resumed.resumed_from_spp == first.spp
    np.testing.assert_array_equal(resumed.image, straight.image)
    np.testing.assert_array_equal(resumed.spp_map, straight.spp_map)
    assert [p.estimated_error for p in resumed.passes] == [
        p.estimated_error for p in straight.passes
    ]


def test_a_resumed_gaussian_render_equals_the_straight_run(tmp_path):
    from progressive.loop.run import render_renderer
    from progressive.mitsuba import MitsubaRenderer, select_variant

    select_variant("auto")
    renderer = MitsubaRenderer(_cornell("gaussian"))
    overrides = {"threshold": 1e-4, "max_spp": 96, "schedule": "predictive"}
    straight = render_renderer(renderer, seed=6, overrides=overrides)
    ckpt = tmp_path / "g.ckpt.npz"
    stop = threading.Event()

    def progress(event):
        if event.pass_index >= 2 and not event.done:
            stop.set()

    first = render_renderer(
        renderer, seed=6, overrides=overrides, checkpoint=ckpt, stop_event=stop, progress=progress
    )
    assert first.stop_reason == "interrupted" and len(first.passes) == 2
    resumed = render_renderer(renderer, seed=6, overrides=overrides, checkpoint=ckpt, resume=True)
    assert resumed.resumed_from_spp == first.spp
    np.testing.assert_array_equal(resumed.image, straight.image)
    assert resumed.spp == straight.spp


def _wait_for(path: Path, proc, timeout=120.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if path.exists():
            return
        if proc.poll() is not None:
            pytest.fail(f"render ended before its checkpoint: {proc.stderr.read()}")
        time.sleep(0.02)
    pytest.fail("no checkpoint appeared")


@pytest.mark.slow
def test_adaptive_cli_resume_after_sigkill_is_bit_identical(tmp_path):
    args = [
        str(SMALL),
        "--adaptive",
        "--threshold",
        "0.05",
        "--max-spp",
        "2048",
        "-D",
        "width=96",
        "-D",
        "height=64",
        "-q",
        "--seed",
        "4",
    ]
    straight = tmp_path / "straight.exr"
    proc = subprocess.run(
        [*CLI, *args, "-o", str(straight)], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "killed.exr"
    proc = subprocess.Popen(
        [*CLI, *args, "-o", str(out), "--resume"], stderr=subprocess.PIPE, text=True
    )
    _wait_for(out.with_suffix(".ckpt.npz"), proc)  # early: after the first pass
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL and not out.exists()
    resumed = subprocess.run(
        [*CLI, *args, "-o", str(out), "--resume"], capture_output=True, text=True, timeout=300
    )
    assert resumed.returncode == 0, resumed.stderr
    meta = json.loads(out.with_suffix(".json").read_text())
    ref = json.loads(straight.with_suffix(".json").read_text())
    assert meta["resumed_from_spp"] > 0
    assert (meta["spp"], meta["spp_mean"], meta["stop_reason"]) == (
        ref["spp"],
        ref["spp_mean"],
        ref["stop_reason"],
    )
    np.testing.assert_array_equal(read_image(out), read_image(straight))
