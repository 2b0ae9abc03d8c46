"""The independent judge (benchmarks/toolkit/judging.py): ColorVideoVDP under the issue-11 protocol.

The tests that run ColorVideoVDP skip when the ``[judge]`` extra is missing (CI does not install
it: it pulls PyTorch); the refusal without it is tested everywhere.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from benchmarks.toolkit import judging as judge

ROOT = Path(__file__).resolve().parent.parent
NEEDS_JUDGE = 'the judge needs ColorVideoVDP: pip install -e ".[judge]" (pulls PyTorch)'


def _scene(rng, shape=(64, 96)):
    """A smooth linear-RGB image in render units (0.1-0.9) with some edges."""
    h, w = shape
    y, x = np.mgrid[0:h, 0:w]
    base = 0.5 + 0.3 * np.sin(x / 7.0) * np.cos(y / 11.0)
    base[:, w // 2 :] *= 0.4
    rgb = np.stack([base, 0.9 * base, 0.7 * base], axis=2)
    return rgb.astype(np.float32)


def _noisy(ref, rng, relative_sd):
    return np.maximum(ref * (1 + relative_sd * rng.standard_normal(ref.shape)), 0).astype(
        np.float32
    )


def test_refuses_without_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "pycvvdp", None)  # import pycvvdp -> ImportError
    with pytest.raises(judge.JudgeMissing, match=r"pip install -e \"\.\[judge\]\""):
        judge.Judge(ppd=60, luminance_scale=100)
    assert not judge.available()


@pytest.mark.parametrize(
    "module",
    [
        "denoise_stop",
        "denoise_cases",
        "denoise_units",
        "schedule_judge",
        "unit_study",
        "presets_bench",
    ],
)
def test_benchmark_mains_refuse_in_one_line_without_the_extra(module):
    """Every judged benchmark refuses the same way (``benchmarks.toolkit.Cli``): its own name,
    the fix, exit 2, before it renders anything."""
    code = textwrap.dedent(f"""
        import sys
        sys.modules["pycvvdp"] = None
        from benchmarks.{module} import main
        raise SystemExit(main([]))
    """)
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"benchmarks.{module}: "), lines
    assert "[judge]" in lines[0] and out.stdout == ""


def test_judge_is_made_once_per_display():
    pytest.importorskip("pycvvdp", reason=NEEDS_JUDGE)
    a, b = judge.judge(ppd=60), judge.judge(ppd=60.0, luminance_scale=100)
    assert a is b and a.protocol.ppd == 60.0 and not a.with_flip
    assert judge.judge(ppd=30) is not a and judge.judge(ppd=60, flip=True) is not a


def test_reanalysing_needs_no_judge(tmp_path):
    # --reanalyse reads saved results: the judge's absence is no reason to refuse.
    code = textwrap.dedent(f"""
        import sys
        sys.modules["pycvvdp"] = None
        from benchmarks.denoise_units import main
        raise SystemExit(main(["--reanalyse", {str(tmp_path / "none.json")!r}]))
    """)
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "no saved results at" in lines[0] and "[judge]" not in lines[0]


def test_cli_refusal_is_one_line_and_exit_2(tmp_path):
    code = textwrap.dedent("""
        import sys
        sys.modules["pycvvdp"] = None
        from benchmarks.judge import main
        raise SystemExit(main(["a.exr", "b.exr"]))
    """)
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "ColorVideoVDP" in lines[0] and "[judge]" in lines[0]
    assert out.stdout == ""


def test_protocol_rejects_bad_viewing():
    with pytest.raises(ValueError, match="ppd must be a positive number"):
        judge.JudgeProtocol(ppd=0, luminance_scale=100)
    with pytest.raises(ValueError, match="luminance_scale must be a positive number"):
        judge.JudgeProtocol(ppd=60, luminance_scale=float("nan"))


@pytest.fixture(scope="module")
def judge60():
    pytest.importorskip("pycvvdp", reason=NEEDS_JUDGE)
    return judge.Judge(ppd=60, luminance_scale=100)


def test_identical_images_score_10_jod(judge60, rng):
    ref = _scene(rng)
    result = judge60.judge(ref, ref)
    assert result.jod == pytest.approx(10.0, abs=1e-4)
    assert result.flip_mean == pytest.approx(0.0, abs=1e-6)


def test_more_noise_scores_lower(judge60, rng):
    ref = _scene(rng)
    jods = [judge60.jod(_noisy(ref, np.random.default_rng(1), sd), ref) for sd in (0.02, 0.08, 0.3)]
    assert 10.0 > jods[0] > jods[1] > jods[2]


def test_result_carries_the_protocol(judge60, rng):
    ref = _scene(rng)
    d = judge60.judge(_noisy(ref, rng, 0.1), ref).as_dict()
    p = d["protocol"]
    assert (
        p["ppd"],
        p["luminance_scale"],
        p["y_peak_cd_m2"],
        p["contrast"],
        p["e_ambient_lux"],
        p["source_colorspace"],
        p["display_name"],
    ) == (60.0, 100.0, 1000.0, 1e5, 10.0, "BT.709-linear", "standard_hdr_linear")
    assert p["cvvdp_version"]
    # One PyTorch thread (the lead's decision: 7-15x faster on the shared 2-core machine, the
    # same JODs), recorded with the judgement.
    assert p["torch_threads"] == judge.THREADS == 1
    assert (d["width_px"], d["height_px"]) == (96, 64)
    json.dumps(d)


def test_dim_display_hides_equal_relative_noise(rng):
    # The eye's contrast sensitivity falls at low luminance: the same relative noise is less
    # visible at 5 cd/m^2 per unit than at 100.
    pytest.importorskip("pycvvdp", reason=NEEDS_JUDGE)
    ref = _scene(rng)
    test = _noisy(ref, np.random.default_rng(2), 0.1)
    bright = judge.judge_pair(test, ref, ppd=60, luminance_scale=100, with_flip=False).jod
    dim = judge.judge_pair(test, ref, ppd=60, luminance_scale=5, with_flip=False).jod
    assert dim > bright + 0.2


def test_higher_ppd_hides_pixel_noise(rng):
    pytest.importorskip("pycvvdp", reason=NEEDS_JUDGE)
    ref = _scene(rng)
    test = _noisy(ref, np.random.default_rng(3), 0.1)
    j30, j90 = (
        judge.judge_pair(test, ref, ppd=p, luminance_scale=100, with_flip=False).jod
        for p in (30, 90)
    )
    assert j90 > j30


def test_never_reaches_the_network():
    # The whole judge (import and a judgement) with every socket call failing: pycvvdp must
    # find its data in the package and nothing may try to download.
    pytest.importorskip("pycvvdp", reason=NEEDS_JUDGE)
    code = textwrap.dedent("""
        import socket
        def refuse(*a, **k):
            raise OSError("network disabled by the test")
        socket.socket.connect = refuse
        socket.socket.connect_ex = refuse
        socket.create_connection = refuse
        socket.getaddrinfo = refuse
        import numpy as np
        from benchmarks.toolkit import judging as judge
        ref = np.full((48, 64, 3), 0.5, np.float32)
        test = ref * np.float32(1.05)
        print(judge.judge_pair(test, ref, ppd=60, luminance_scale=100).jod)
    """)
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert 0 < float(out.stdout.strip().splitlines()[-1]) <= 10
