"""CI's drift check lists every dependency the installed project declares, with its version."""

from __future__ import annotations

import subprocess
import sys
from importlib import metadata
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_ci_prints_every_declared_dependency_with_its_version():
    done = subprocess.run(
        [sys.executable, str(REPO / ".ci" / "versions.py")],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    lines = done.stdout.splitlines()
    listed = {line.split()[1].lower(): line.split()[2] for line in lines[1:]}
    for name in (
        "mitsuba",
        "drjit",
        "numpy",
        "scipy",
        "openimageio",
        "pyoidn",
        "tqdm",
        "matplotlib",
    ):
        assert listed[name] == metadata.version(name)
    assert "cvvdp" in listed  # an extra's package is listed, installed or not
