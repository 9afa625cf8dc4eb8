"""Meshcat viewer (see :mod:`ccbf_manip.viewer.viewer`): server, recording, HTML export, drawing.

``from ccbf_manip.viewer import Viewer, RobotDrawing, start_server, MeshcatServer`` as before the
split into this subpackage.
"""

from .drawing import BACKGROUND as BACKGROUND
from .drawing import CLOSEST_COLOR as CLOSEST_COLOR
from .drawing import DEFAULT_OBSTACLE_COLOR as DEFAULT_OBSTACLE_COLOR
from .drawing import TRAIL_COLOR as TRAIL_COLOR
from .drawing import Color as Color
from .drawing import RobotDrawing
from .recording import RecordingWindow
from .server import MeshcatServer, start_server
from .viewer import Viewer


def __getattr__(name: str) -> type[RecordingWindow]:
    """``_RecordingWindow``: the deprecated name of :class:`~ccbf_manip.viewer.recording.RecordingWindow`."""
    if name == "_RecordingWindow":
        import warnings

        warnings.warn(
            "ccbf_manip.viewer._RecordingWindow is deprecated: use ccbf_manip.viewer.recording.RecordingWindow",
            DeprecationWarning,
            stacklevel=2,
        )
        return RecordingWindow
    raise AttributeError(f"module 'ccbf_manip.viewer' has no attribute {name!r}")


__all__ = ["MeshcatServer", "RobotDrawing", "Viewer", "start_server"]
