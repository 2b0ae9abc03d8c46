"""The benchmarks' error for bad input (the judge's own, ``JudgeMissing``, is in ``judge``)."""


class BadInput(ValueError):
    """Input a benchmark refuses before it renders; the message says what to give instead."""
