"""python -m progressive.cli: the same as the ``progressive`` command."""

from . import console_main

console_main()
