"""What every study of the stop (``benchmarks.firefly_deficit``, ``benchmarks.splat_reference``,
``benchmarks.equal_halves``) shares: its units are in the registry only while it runs, and a missing ``--judge`` file is one
line, exit code 2."""

from __future__ import annotations

import subprocess
import sys

import pytest

from benchmarks import equal_halves, firefly_deficit, splat_reference, stop_trace

STUDIES = {
    "benchmarks.firefly_deficit": [firefly_deficit.FireflyJod(v) for v in firefly_deficit.VARIANTS],
    "benchmarks.splat_reference": [splat_reference.SplatJod()],
    "benchmarks.equal_halves": [equal_halves.HalvesJod()],
}


@pytest.mark.parametrize("module", STUDIES)
def test_a_studys_units_leave_the_registry_as_the_package_ships_it(module):
    from progressive.units import unit_names

    shipped = unit_names()
    units = STUDIES[module]
    with stop_trace.registered(units):
        assert set(unit_names()) == set(shipped) | {u.name for u in units}
    assert unit_names() == shipped


@pytest.mark.parametrize("module", STUDIES)
def test_a_study_refuses_a_missing_judge_file_in_one_line(module, tmp_path):
    missing = str(tmp_path / "no.json")
    proc = subprocess.run(
        [sys.executable, "-m", module, "--judge", missing, "--out", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "--judge" in proc.stderr
