"""``python -m ccbf_manip.bench``."""

from .cli import main

main()
