"""Watch a tracked run: a live MeshCat replay on 127.0.0.1, or one self-contained HTML file.

Both show the same scene (:mod:`kinsmooth.show.replay_scene`): the robot's visual meshes, the desired
path, the achieved end-effector trace, the traces of failed trials, the barrier events and path-barrier
intersections. The chosen run is a MeshCat animation: play, pause and scrub in the viewer's "Animations"
controls.

:func:`replay` serves the scene live (the MeshCat server runs in a thread of this process);
:func:`to_html` writes it into one HTML file with the viewer's JavaScript inlined from the installed
``meshcat`` package, so it opens with no server and no network.
"""

from __future__ import annotations

import asyncio
import base64
import contextlib
import io
import json
import os
import socket
import threading
import webbrowser
from collections.abc import Sequence
from html import escape
from pathlib import Path as FilePath

import meshcat
import numpy as np
import umsgpack

from ..errors import ReplayError
from ..path import Path
from ..robot import Robot
from ..tracker import TrackResult
from .outputs import write_file
from .replay_scene import build_scene


class _Recorder:
    """A MeshCat window stand-in that keeps the commands it is sent, msgpack-encoded, in order."""

    def __init__(self):
        self.commands: list[bytes] = []

    def send(self, command) -> None:
        self.commands.append(umsgpack.packb(command.lower()))


# -- offline: one HTML file --------------------------------------------------------------------------
_HTML = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script>
{viewer_js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function () {{
  var commands = {commands};
  for (var i = 0; i < commands.length; i++) {{
    var bytes = atob(commands[i]), buffer = new Uint8Array(bytes.length);
    for (var j = 0; j < bytes.length; j++) buffer[j] = bytes.charCodeAt(j);
    viewer.handle_command_bytearray(buffer);
  }}
}})();
</script>
</body>
</html>
"""


def viewer_javascript() -> str:
    """The MeshCat viewer's JavaScript bundle from the installed ``meshcat`` package."""
    return (FilePath(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text(encoding="utf-8")


def html(robot: Robot, result: TrackResult, trials: Sequence[TrackResult] = (), path: Path | None = None,
         intersections: Sequence[Sequence[float]] = (), segments: np.ndarray | None = None,
         barriers: Sequence = ()) -> str:
    """The self-contained HTML text of the replay (see :func:`to_html`)."""
    recorder = _Recorder()
    build_scene(meshcat.Visualizer(window=recorder), robot, result, trials, path, intersections, segments,
                barriers)
    commands = json.dumps([base64.b64encode(c).decode("ascii") for c in recorder.commands])
    title = escape(f"kinsmooth replay: {robot.name}, {result.status.value}")
    # "</" cannot occur in base64; the bundle is inlined as the meshcat server does.
    return _HTML.format(title=title, viewer_js=viewer_javascript(), commands=commands)


def to_html(robot: Robot, result: TrackResult, file: str | os.PathLike, trials: Sequence[TrackResult] = (),
            path: Path | None = None, intersections: Sequence[Sequence[float]] = (),
            segments: np.ndarray | None = None, barriers: Sequence = ()) -> FilePath:
    """Write the replay into one HTML file that opens with no server and no network.

    The file is written to a temporary name in the same folder, then renamed into place.

    Returns:
        The file written.
    """
    return write_file(file, html(robot, result, trials, path, intersections, segments, barriers))


# -- live: a MeshCat server on 127.0.0.1 -------------------------------------------------------------
class LiveReplay:
    """A MeshCat server on ``host`` (127.0.0.1: this machine only), run in a background thread of this
    process. Both its sockets, the ZeroMQ command socket and the HTTP/websocket server, listen on ``host``.

    Args:
        port: HTTP port of the viewer; ``None`` takes the first free port from 7000.
        host: the address to listen on.

    Attributes:
        url: the viewer's address (``http://127.0.0.1:PORT/static/``).
        visualizer: a ``meshcat.Visualizer`` connected to the server.
    """

    def __init__(self, port: int | None = None, host: str = "127.0.0.1"):
        check_listen(host, port)
        started, failure = threading.Event(), []

        def serve():
            asyncio.set_event_loop(asyncio.new_event_loop())
            try:
                self._bridge = _bridge_class()(host=host, port=port)
            except Exception as exc:  # reported in the caller's thread below
                failure.append(exc)
                started.set()
                return
            started.set()
            self._bridge.run()
            self._bridge.zmq_stream.close(linger=0)
            self._bridge.ioloop.close(all_fds=True)  # the HTTP listening socket and the websockets

        self._thread = threading.Thread(target=serve, name="kinsmooth-meshcat", daemon=True)
        self._thread.start()
        started.wait()
        if failure:
            raise ReplayError(f"cannot start the MeshCat server on {host} port {port}: {failure[0]}")
        self.url = self._bridge.web_url
        with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL; the caller decides
            window = meshcat.visualizer.ViewerWindow(zmq_url=self._bridge.zmq_url, start_server=False,
                                                     server_args=[])
        self.visualizer = meshcat.Visualizer(window=window)

    def close(self) -> None:
        """Stop the server and free its ports."""
        self.visualizer.window.zmq_socket.close(linger=0)
        loop = self._bridge.ioloop
        loop.add_callback(loop.stop)
        self._thread.join(timeout=5)

    def __enter__(self) -> LiveReplay:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def check_listen(host: str, port: int | None = None) -> None:
    """Raise :class:`ReplayError` unless this machine can listen on ``host`` (at ``port``, if given): meshcat,
    asked for a free port on an address it cannot bind, tries port after port without end."""
    try:
        family, kind, proto, _, address = socket.getaddrinfo(host, port or 0, type=socket.SOCK_STREAM)[0]
        with socket.socket(family, kind, proto) as probe:
            if os.name == "posix":  # as tornado binds: a port in TIME_WAIT after a viewer closed is free
                probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            probe.bind(address)
    except (OSError, UnicodeError) as exc:
        where = f"host '{host}'" + (f" port {port}" if port else "")
        raise ReplayError(f"cannot listen on {where}: {getattr(exc, 'strerror', None) or exc}") from None


def _bridge_class():
    """meshcat's server, with its HTTP server listening on its ``host`` only (meshcat 0.3 listens on every
    interface: ``app.listen(port)`` has no address)."""
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    class Bridge(ZMQWebSocketBridge):
        def make_app(self):
            app = super().make_app()
            listen = app.listen
            app.listen = lambda port, **kwargs: listen(port, address=self.host, **kwargs)
            return app

    return Bridge


def replay(robot: Robot, result: TrackResult, trials: Sequence[TrackResult] = (), path: Path | None = None,
           intersections: Sequence[Sequence[float]] = (), port: int | None = None,
           open_browser: bool = False, segments: np.ndarray | None = None,
           barriers: Sequence = (), host: str = "127.0.0.1") -> LiveReplay:
    """Serve the replay live on ``host`` (default 127.0.0.1); the caller keeps it alive and calls
    ``close()``.

    Returns:
        The running server; its ``url`` is the viewer's address.
    """
    live = LiveReplay(port, host)
    try:
        build_scene(live.visualizer, robot, result, trials, path, intersections, segments, barriers)
    except BaseException:
        live.close()
        raise
    if open_browser:
        webbrowser.open(live.url, new=2)
    return live
