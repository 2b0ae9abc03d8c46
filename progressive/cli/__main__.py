"""python -m progressive.cli: the same as the ``progressive`` command."""

import sys

from . import main

sys.exit(main())
