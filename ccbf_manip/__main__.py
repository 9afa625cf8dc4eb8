"""``python -m ccbf_manip`` = the ``ccbf-manip`` command."""

import sys

from .cli import main

sys.exit(main())
