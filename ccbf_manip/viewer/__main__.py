"""``python -m ccbf_manip.viewer``: a meshcat server bound to 127.0.0.1 (see :mod:`ccbf_manip.viewer.server`)."""

from .server import serve

serve()
