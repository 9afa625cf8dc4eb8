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

#: The name used before the split (tests import it).
_RecordingWindow = RecordingWindow

__all__ = ["MeshcatServer", "RobotDrawing", "Viewer", "start_server"]
