"""Meshcat viewer (see :mod:`ccbf_manip.viewer.viewer`): server, recording, HTML export, drawing.

``from ccbf_manip.viewer import Viewer, RobotDrawing, start_server, MeshcatServer`` as before the
split into this subpackage.
"""

from .._optional import require

require("meshcat", extra="viewer", needed_by="ccbf_manip.viewer")

from .drawing import BACKGROUND as BACKGROUND  # noqa: E402
from .drawing import CLOSEST_COLOR as CLOSEST_COLOR  # noqa: E402
from .drawing import DEFAULT_OBSTACLE_COLOR as DEFAULT_OBSTACLE_COLOR  # noqa: E402
from .drawing import TRAIL_COLOR as TRAIL_COLOR  # noqa: E402
from .drawing import Color as Color  # noqa: E402
from .drawing import RobotDrawing  # noqa: E402
from .recording import RecordingWindow  # noqa: E402
from .server import MeshcatServer, start_server  # noqa: E402
from .viewer import Viewer  # noqa: E402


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
