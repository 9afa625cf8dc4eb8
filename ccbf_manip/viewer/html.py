"""Static HTML export of meshcat scenes.

Meshcat animations of trajectories, and self-contained pages (meshcat's JavaScript inlined,
the scene as packed commands).
"""

from __future__ import annotations

import base64
import html as _html
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation

from .drawing import _fade, _material, _segment_matrix

if TYPE_CHECKING:
    from .drawing import RobotDrawing, ViewerHost

__all__ = ["animate_drawing", "html_page", "overlay_text"]


def _meshcat_js() -> str:
    path = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    return path.read_text(encoding="utf-8")


def html_page(commands: Sequence[bytes], *, title: str, overlay: str) -> str:
    """A self-contained HTML page that replays packed meshcat ``commands`` (meshcat's JavaScript inlined)."""
    # Commands are decoded synchronously, in order (meshcat's own export uses fetch() on data
    # URLs, whose promises may resolve out of order: an animation could arrive before its
    # objects). "</script" cannot occur in base64 text.
    blobs = ",\n".join(f'"{base64.b64encode(c).decode("ascii")}"' for c in commands)
    js = _meshcat_js().replace("</script", "<\\/script")
    box = f'<div id="ccbf-overlay">{overlay}</div>' if overlay else ""
    return f"""<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{_html.escape(title)}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#ccbf-overlay {{ position: absolute; left: 8px; top: 8px; padding: 6px 10px; background: rgba(255,255,255,0.85);
  font: 13px/1.35 monospace; white-space: pre; border-radius: 4px; pointer-events: none; color: #222; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
{box}
<script>{js}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var ccbfCommands = [
{blobs}
];
var ccbfErrors = 0;
for (var i = 0; i < ccbfCommands.length; i++) {{
  var s = atob(ccbfCommands[i]);
  var b = new Uint8Array(s.length);
  for (var j = 0; j < s.length; j++) b[j] = s.charCodeAt(j);
  try {{ viewer.handle_command_bytearray(b); }} catch (e) {{ ccbfErrors++; console.error("ccbf_manip: command " + i + ": " + e); }}
}}
ccbfCommands = null;
window.ccbfReady = true;
</script>
</body>
</html>
"""


def overlay_text(trajectory, others=None) -> str:
    """The text box of an exported page: per run, its label and outcome."""
    rows = [(trajectory.meta.get("label", "run"), trajectory)]
    rows += [(tr.meta.get("label", name), tr) for name, tr in (others or {}).items()]
    lines = []
    for name, tr in rows:
        s = tr.summary()
        tg = f"{s['time_to_goal']:.2f} s" if s["time_to_goal"] is not None else "—"
        contact = [
            f"{what} {n} steps"
            for what, key in (("in collision", "in_collision"), ("constant overlap", "constant_overlap"))
            if (n := s["filter_status"].get(key, 0))
        ]
        lines.append(
            f"{name}: {s['status']}, time to goal {tg}, min D {s['min_D']:.3f}, min distance {s['min_distance']:.3f} m"
            + "".join(f", {c}" for c in contact)
        )
    return "\n".join(lines)


def animate_drawing(
    viewer: ViewerHost,
    anim: Animation,
    d: RobotDrawing,
    tr: Any,
    *,
    frames: int,
    fps: float,
    speed: float,
    t_end: float,
) -> None:
    """Add the frames of one drawing's trajectory ``tr`` to ``anim`` (see :meth:`Viewer.animation`).

    Frame i shows time t = min(t_end, i·speed/fps): robot and obstacle poses, the closest pair, a
    marker on the trail frame; the whole trail is drawn once, as a static line.
    """
    nodes = d.visual_nodes()
    model, data = d.model, d.viz.data
    geo = {
        pin.GeometryType.VISUAL: (d.viz.visual_model, d.viz.visual_data),
        pin.GeometryType.COLLISION: (d.viz.collision_model, d.viz.collision_data),
    }
    kinds = sorted({k for _, _, k in nodes}, key=int)
    poses = tr.meta.get("obstacle_poses") if getattr(tr, "meta", None) else None
    path = []
    for i in range(frames):
        t = min(t_end, i * speed / fps)
        k = max(min(int(np.searchsorted(tr.t, t, side="right")) - 1, len(tr.t) - 1), 0)
        q = tr.q[k]
        pin.forwardKinematics(model, data, q)
        for kind in kinds:
            pin.updateGeometryPlacements(model, data, *geo[kind])
        pin.updateFramePlacement(model, data, d.frame_id)
        p = data.oMf[d.frame_id].translation.copy()
        path.append(p)
        with anim.at_frame(viewer.vis, i) as f:
            for node, go, kind in nodes:
                gm, gd = geo[kind]
                f[node].set_transform(gd.oMg[gm.getGeometryId(go.name)].homogeneous)
                if np.any(np.asarray(go.meshScale) != 1.0):
                    f[node].set_property("scale", "vector3", [float(s) for s in go.meshScale])
            if poses and viewer.scene is not None:
                for name, M in poses[min(k, len(poses) - 1)].items():
                    if name in viewer.scene:
                        f[f"{viewer.prefix}/obstacles/{name}"].set_transform(np.asarray(M))
                        viewer.scene.set_pose(name, np.asarray(M))
            marker = np.eye(4)
            marker[:3, 3] = p
            f[f"{d.root}_marks/marker"].set_transform(marker)
            if d.closest_enabled:
                c = viewer._closest_pair(d, q, None)
                if c is not None:
                    M, L = _segment_matrix(c[1], c[2])
                    f[f"{d.root}_marks/closest/line"].set_transform(M)
                    f[f"{d.root}_marks/closest/line"].set_property("scale", "vector3", [max(L, 1e-6), 1.0, 1.0])
                    T1, T2 = np.eye(4), np.eye(4)
                    T1[:3, 3], T2[:3, 3] = c[1], c[2]
                    f[f"{d.root}_marks/closest/p1"].set_transform(T1)
                    f[f"{d.root}_marks/closest/p2"].set_transform(T2)
    # static objects of the animation: the whole trail and a marker on the trail frame
    if d.trail_enabled and len(path) >= 2:
        pts = np.array(path, dtype=np.float32).T
        d._vis("trail").set_object(
            mg.Line(
                mg.PointsGeometry(pts, color=_fade(pts.shape[1], d.trail_color, viewer.background[1], gamma=0.7)),
                mg.LineBasicMaterial(vertexColors=True, linewidth=2),
            )
        )
    d._vis("marker").set_object(mg.Sphere(0.015), _material((*d.trail_color, 1.0)))
    if d.closest_enabled:
        d._vis("closest").set_property("visible", True)
    d._vis("label").delete()
