"""The bad-input rule, checked on a finished CLI subprocess: one line, exit code 2, no traceback."""

from __future__ import annotations

EXIT_BAD_INPUT = 2


def one_line_error(proc, pattern: str) -> None:
    """``proc`` failed as bad input: exit code 2 and one stderr line that contains ``pattern``."""
    assert proc.returncode == EXIT_BAD_INPUT, (proc.returncode, proc.stderr)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert pattern in lines[0], lines[0]
    assert ".tmp" not in lines[0]  # never a temporary file's name
