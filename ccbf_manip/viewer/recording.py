"""A meshcat "window" that records every command (and forwards it to a server if any).

Every command sent to meshcat is recorded locally (the same scene tree the server keeps), so
the static HTML page is built without asking the server and works even after it is gone.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import umsgpack
from meshcat.servers.tree import SceneTree, find_node, walk

from .html import html_page

__all__ = ["RecordingWindow"]


class RecordingWindow:
    """Stand-in for ``meshcat.visualizer.ViewerWindow``.

    Keeps the scene tree the meshcat server would keep (objects, transforms, properties,
    animations) so that :meth:`static_html` works without a server, and forwards each command
    to a real server when connected. A server that stops answering (``timeout`` seconds) is
    dropped with a warning; recording continues.
    """

    def __init__(self, zmq_url: str | None = None, *, web_url: str | None = None, timeout: float = 15.0) -> None:
        self.tree = SceneTree()
        self.zmq_url = zmq_url
        self.web_url = web_url
        self.timeout_ms = int(timeout * 1000)
        self.socket: Any = None  # a zmq.REQ socket while connected
        self.sent = 0
        if zmq_url is not None:
            import zmq

            self._zmq = zmq
            self.context: Any = zmq.Context.instance()
            socket = self._connect()
            if self.web_url is None:
                socket.send(b"url")
                self.web_url = self._recv("asking the server for its URL").decode("utf-8")
                # meshcat's own client reconnects after asking for the URL (see ViewerWindow).
                self._connect()

    def _connect(self) -> Any:
        if self.socket is not None:
            self.socket.close(linger=0)
        self.socket = self.context.socket(self._zmq.REQ)
        self.socket.setsockopt(self._zmq.LINGER, 0)
        self.socket.connect(self.zmq_url)
        return self.socket

    def _recv(self, what: str) -> bytes:
        if not self.socket.poll(self.timeout_ms):
            self.socket.close(linger=0)
            self.socket = None
            raise TimeoutError(f"meshcat server at {self.zmq_url} did not answer within {self.timeout_ms} ms ({what})")
        return self.socket.recv()

    @property
    def connected(self) -> bool:
        """Whether a meshcat server is attached."""
        return self.socket is not None

    # -- meshcat's window interface ---------------------------------------------------------
    def send(self, command) -> None:
        """Send a meshcat command (and record it)."""
        data = command.lower()
        packed = umsgpack.packb(data)
        self.send_raw(data["type"], data["path"], packed)

    def send_raw(self, kind: str, path: str, packed: bytes, *, record: bool = True) -> None:
        """Send an already packed command (recorded unless ``record`` is False)."""
        if record:
            self._record(kind, path, packed)
        if self.socket is None:
            return
        try:
            self.socket.send_multipart([kind.encode("utf-8"), path.encode("utf-8"), packed])
            self._recv(kind)
            self.sent += 1
        except TimeoutError as exc:
            warnings.warn(f"{exc}; the viewer keeps recording but stops streaming", RuntimeWarning, stacklevel=3)

    def open(self) -> None:
        """Open the viewer's page in a browser (no-op without a server)."""
        if self.web_url:
            import webbrowser

            webbrowser.open(self.web_url, new=2)

    def clients(self) -> int | None:
        """Number of connected browsers (servers started by :func:`start_server` only), else None."""
        if self.socket is None:
            return None
        self.socket.send(b"ccbf_clients")
        try:
            reply = self._recv("ccbf_clients")
        except TimeoutError:
            return None
        try:
            return int(reply)
        except ValueError:  # another meshcat server: "error: unrecognized comand"
            return None

    def wait(self) -> str:
        """Block until a browser is connected (meshcat's own "wait"; no timeout)."""
        if self.socket is None:
            return "no server"
        self.socket.send(b"wait")
        return self.socket.recv().decode("utf-8")

    def get_scene(self) -> str:
        """The recorded scene as a static HTML page (meshcat's ``Visualizer.static_html`` interface)."""
        return self.static_html()

    # -- local scene tree (mirrors meshcat.servers.zmqserver.ZMQWebSocketBridge.handle_zmq) --
    def _record(self, kind: str, path: str, packed: bytes) -> None:
        parts = [p for p in path.split("/") if p]
        if kind == "set_transform":
            find_node(self.tree, parts).transform = packed
        elif kind == "set_object":
            node = find_node(self.tree, parts)
            node.object = packed
            node.properties = []
        elif kind == "set_property":
            node = find_node(self.tree, parts)
            key = umsgpack.unpackb(packed).get("property")
            node.properties = [p for p in node.properties if p[0] != key] + [(key, packed)]
        elif kind == "set_animation":
            find_node(self.tree, parts).animation = packed
        elif kind == "delete":
            if parts:
                parent = find_node(self.tree, parts[:-1])
                parent.pop(parts[-1], None)
            else:
                self.tree = SceneTree()

    def commands(self) -> list[bytes]:
        """The recorded scene as packed meshcat commands, in the order a browser needs them."""
        out: list[bytes] = []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(p for _, p in node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                out.append(node.animation)
        return out

    def static_html(self, *, extra: Sequence[bytes] = (), title: str = "ccbf_manip", overlay: str = "") -> str:
        """A self-contained HTML page (meshcat's JavaScript inlined) drawing the recorded scene."""
        return html_page(self.commands() + list(extra), title=title, overlay=overlay)
