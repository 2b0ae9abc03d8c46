"""What a plain ``progressive render`` loads: nothing that only other commands or options need.

The command's time limit counts from the process's start (issue 9), so every module it imports
is render time lost. These checks read ``sys.modules`` in a real CLI subprocess (a real tiny
render, the EXR written); they time nothing, so a busy machine cannot fail them.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SMALL = Path(__file__).parent / "data" / "small.xml"

#: Loaded only by the options or commands that use them: the plot (--plot), the terminal bar
#: (a tty), Dask (batch), the denoiser (--denoise), the judges of the benchmarks, the Tukey
#: window of metric_core (scipy.signal).
NOT_FOR_A_PLAIN_RENDER = (
    "matplotlib",
    "tqdm",
    "dask",
    "distributed",
    "progressive.batch",
    "pyoidn",
    "torch",
    "pycvvdp",
    "flip_evaluator",
    "scipy.signal",
    "asyncio",
)


def modules_after(code: str) -> set[str]:
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=180
    )
    assert proc.returncode == 0, proc.stderr
    return set(json.loads(proc.stdout.splitlines()[-1]))


def loaded(modules: set[str], names) -> list[str]:
    return sorted(n for n in names if n in modules)


@pytest.mark.parametrize(
    "flags, unit_modules",
    [
        ([], ["scipy.ndimage"]),  # the presets' jod unit: the JOD model filters in space
        (["--threshold", "0.5"], []),  # a bare threshold: the relative unit, which does not
    ],
)
def test_a_plain_render_imports_only_what_it_needs(tmp_path, flags, unit_modules):
    out = tmp_path / "small.exr"
    # Not -q: the progress goes to a pipe (plain lines), as in a log.
    argv = ["render", str(SMALL), "-o", str(out), "--max-spp", "4", "--time-limit", "60", *flags]
    modules = modules_after(
        "import json, sys\n"
        "from progressive.cli import main\n"
        f"code = main({argv!r})\n"
        "assert code == 0, code\n"
        "print(json.dumps(sorted(sys.modules)))\n"
    )
    assert out.is_file() and out.with_suffix(".json").is_file()
    # The check sees the real path: the renderer, the metric and the EXR writer were loaded.
    assert loaded(modules, ("mitsuba", "drjit", "metric_core", "scipy.fft", "OpenImageIO")) == [
        "OpenImageIO",
        "drjit",
        "metric_core",
        "mitsuba",
        "scipy.fft",
    ]
    assert loaded(modules, NOT_FOR_A_PLAIN_RENDER) == []
    assert loaded(modules, ["scipy.ndimage"]) == unit_modules


def test_parsing_the_command_line_loads_no_numerics():
    # Until a command runs, only the standard library: Ctrl-C handling is in place before
    # NumPy, SciPy and Mitsuba start loading, and a bad flag is reported at once.
    modules = modules_after(
        "import json, sys\n"
        "from progressive.cli import build_parser\n"
        "build_parser().parse_args(['render', 'scene.xml', '--time-limit', '4'])\n"
        "print(json.dumps(sorted(sys.modules)))\n"
    )
    assert (
        loaded(
            modules, ("numpy", "scipy", "metric_core", "mitsuba", "drjit", *NOT_FOR_A_PLAIN_RENDER)
        )
        == []
    )
