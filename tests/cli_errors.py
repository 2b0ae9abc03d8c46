"""The bad-input rule, checked on the CLI: one line, exit code 2, no traceback.

:func:`one_line_error` judges a finished subprocess; :func:`main_error` runs the command in this
process (``progressive.cli.main``), which costs milliseconds when the input is refused before
Mitsuba loads, as bad input must be.
"""

from __future__ import annotations

EXIT_BAD_INPUT = 2


def _judge(code: int, stderr: str, pattern: str, expected_code: int = EXIT_BAD_INPUT) -> str:
    assert code == expected_code, (code, stderr)
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr
    assert pattern in lines[0], lines[0]
    assert ".tmp" not in lines[0]  # never a temporary file's name
    return lines[0]


def one_line_error(proc, pattern: str) -> None:
    """``proc`` failed as bad input: exit code 2 and one stderr line that contains ``pattern``."""
    _judge(proc.returncode, proc.stderr, pattern)


def main_error(capture, argv, pattern: str, *, code: int = EXIT_BAD_INPUT) -> str:
    """``progressive ARGV`` in this process ends with ``code`` and one stderr line holding
    ``pattern`` (``capture``: pytest's capsys, or capfd where a C library writes to fd 2);
    nothing on stdout. Returns the line."""
    from progressive import cli

    capture.readouterr()  # what earlier steps printed is not this command's
    try:
        result = cli.main([str(a) for a in argv])
    except SystemExit as exc:  # argparse ends the process itself (one line, exit 2)
        result = exc.code
    out, err = capture.readouterr()
    assert out == "", out
    return _judge(result, err, pattern, code)
