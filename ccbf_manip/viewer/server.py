"""The meshcat server process, bound to 127.0.0.1 only.

meshcat 0.3.2's own ``meshcat.Visualizer()`` binds the ZMQ socket to 127.0.0.1 but its
HTTP/websocket server to *every* interface (``0.0.0.0`` and ``::``). :func:`start_server` runs
this module as a child process (``python .../ccbf_manip/viewer/server.py``; ``python -m
ccbf_manip.viewer`` runs it too) which starts the same server with Tornado's listen
address forced to ``127.0.0.1``, and answers one extra ZMQ request, ``ccbf_clients`` (how many
browsers are connected).

The child ends with its parent, however the parent ends (even ``SIGKILL``): :func:`start_server`
passes ``--parent-pid`` and keeps the write end of the child's stdin; the child exits when that
pipe reaches end of file or when its parent process id changes (checked every
:data:`PARENT_POLL` seconds).

The child is started by file path rather than with ``-m`` so that it imports only meshcat and
Tornado, not ``ccbf_manip`` (measured: 0.25 s and 54 MB against 0.9 s and 190 MB with the
package's Pinocchio/Coal imports).
"""

from __future__ import annotations

import argparse
import atexit
import os
import select
import subprocess
import sys
import threading
from pathlib import Path

__all__ = ["MeshcatServer", "serve", "start_server"]

#: Seconds between the child's checks that its parent is alive (a blocked read on the stdin
#: pipe notices at once; the poll covers a write end inherited by a forked grandchild).
PARENT_POLL = 0.5


class MeshcatServer:
    """A meshcat server subprocess bound to 127.0.0.1 (see :func:`start_server`).

    Attributes:
        zmq_url, web_url:
            Where to send commands, and the page to open in a browser.
        process:
            The :class:`subprocess.Popen` object.
    """

    def __init__(self, process: subprocess.Popen, zmq_url: str, web_url: str) -> None:
        self.process = process
        self.zmq_url = zmq_url
        self.web_url = web_url
        atexit.register(self.stop)

    @property
    def alive(self) -> bool:
        """True while the server process runs."""
        return self.process.poll() is None

    def stop(self) -> None:
        """Terminate the server process (idempotent)."""
        p = self.process
        if p.stdin is not None and not p.stdin.closed:
            p.stdin.close()  # end of file on the child's stdin: it exits by itself too
        if p.poll() is None:
            p.terminate()
            try:
                p.wait(timeout=3)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=3)


def start_server(*, timeout: float = 30.0) -> MeshcatServer:
    """Start a meshcat server (ZMQ + HTTP/websocket) listening on 127.0.0.1 only.

    Ports are the first free ones from 6000 (ZMQ) and 7000 (HTTP), as with ``meshcat-server``.

    Raises:
        RuntimeError:
            If the server exits or does not report its URLs within ``timeout`` seconds.
    """
    proc = subprocess.Popen(
        [sys.executable, "-u", str(Path(__file__).resolve()), "--parent-pid", str(os.getpid())],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        stdin=subprocess.PIPE,  # never written: its end of file tells the child that we are gone
        start_new_session=True,
    )
    urls: dict[str, str] = {}
    done = threading.Event()

    def reader() -> None:
        assert proc.stdout is not None
        for raw in proc.stdout:
            line = raw.decode("utf-8", "replace").strip()
            for key in ("zmq_url", "web_url"):
                if line.startswith(key + "="):
                    urls[key] = line.split("=", 1)[1]
            if len(urls) == 2:
                done.set()
        done.set()  # EOF: the process ended

    threading.Thread(target=reader, daemon=True, name="meshcat-server-stdout").start()
    if not done.wait(timeout) or len(urls) != 2:
        code = proc.poll()
        if code is None:
            proc.kill()
        raise RuntimeError(
            "could not start the meshcat server "
            + (f"(exit code {code})" if code is not None else f"(no URL after {timeout:g} s)")
            + f": {sys.executable} {Path(__file__).resolve()} (meshcat.servers.zmqserver with a 127.0.0.1 listener)"
        )
    return MeshcatServer(proc, urls["zmq_url"], urls["web_url"])


# ----------------------------------------------------------------------------------------
# the child process
# ----------------------------------------------------------------------------------------
def _watch_parent(parent: int) -> None:
    """Exit the process when ``parent`` is gone: end of file on stdin, or a new parent process id."""
    fd: int | None = sys.stdin.fileno() if sys.stdin is not None else None
    while True:
        if os.getppid() != parent:
            os._exit(0)
        if fd is None:
            threading.Event().wait(PARENT_POLL)
            continue
        ready, _, _ = select.select([fd], [], [], PARENT_POLL)
        if ready and not os.read(fd, 4096):
            os._exit(0)


def serve(argv: list[str] | None = None) -> None:
    """Run meshcat's ZMQ/websocket bridge with every listener on 127.0.0.1 (blocks).

    ``--parent-pid PID``: exit when that process ends (see the module docstring). The other
    arguments go to ``meshcat.servers.zmqserver.main`` (e.g. ``["--zmq-url", ...]``).
    """
    ap = argparse.ArgumentParser(add_help=False)
    ap.add_argument("--parent-pid", type=int, default=None)
    own, rest = ap.parse_known_args(sys.argv[1:] if argv is None else argv)
    if own.parent_pid is not None:
        threading.Thread(target=_watch_parent, args=(own.parent_pid,), daemon=True, name="parent-watch").start()
    # Run by file path, this directory is sys.path[0], and its html.py would shadow the
    # standard library's html (which Tornado imports).
    here = Path(__file__).resolve().parent
    if sys.path and sys.path[0] and Path(sys.path[0]).resolve() == here:
        sys.path.pop(0)
    import tornado.web
    from meshcat.servers import zmqserver

    listen = tornado.web.Application.listen

    def listen_localhost(self, port, address="127.0.0.1", **kwargs):
        # meshcat 0.3.2 calls app.listen(port) without an address: every interface.
        return listen(self, port, address="127.0.0.1", **kwargs)

    tornado.web.Application.listen = listen_localhost  # type: ignore[method-assign]
    handle = zmqserver.ZMQWebSocketBridge.handle_zmq

    def handle_zmq(self, frames):
        # extra request: how many browsers are connected (answered at once, unlike "wait")
        if frames and frames[0] == b"ccbf_clients":
            self.zmq_socket.send(str(len(self.websocket_pool)).encode())
            return
        handle(self, frames)

    zmqserver.ZMQWebSocketBridge.handle_zmq = handle_zmq
    sys.argv = ["ccbf-meshcat-server", *rest]
    zmqserver.main()


if __name__ == "__main__":
    serve()
