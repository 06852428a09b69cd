"""`gcs view`: serve the page (viser, bound to 127.0.0.1 only) and update it at a modest rate from
the live fleet or a replay, until Ctrl-C or SIGTERM.

Why viser: its web client (React + three.js) is one self-contained HTML file inside its wheel,
served by the Python process itself, so the page works with no internet (no CDN script, font or
HDRI: the suite checks that in Chromium with every other request refused); the scene is driven
from Python with handles whose props are updated in place (positions, quaternions wxyz, +z up,
as our ENU/FLU frames), GUI elements (HTML, sliders, buttons) share the same socket, and it is a
maintained, pip-installable library (BSD/Apache). rerun-sdk also ships its viewer, but as a
separate WebAssembly app with its own recording model: a fine logger, a heavier fit for a live
operator page with our own table and banner."""
from __future__ import annotations

import contextlib
import errno
import io
import signal
import socket
import threading
import time

from flightcore.errors import UserError
from gcs.view.params import PARAMS, ViewParams
from gcs.view.scene import FleetScene, TextPanel

HOST = "127.0.0.1"
REPLAY_SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x")


def check_port_free(port: int) -> None:
    """--port: one line when 127.0.0.1:port cannot be bound (viser would silently take the next one)."""
    probe = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)   # as the server binds: TIME_WAIT is no obstacle
    try:
        probe.bind((HOST, port))
    except OSError as exc:
        why = "in use (another gcs view?)" if exc.errno == errno.EADDRINUSE else (exc.strerror or str(exc))
        raise UserError(f"--port: {HOST}:{port} is {why}" if exc.errno == errno.EADDRINUSE
                        else f"--port: cannot listen on {HOST}:{port} ({why})") from None
    finally:
        probe.close()


def start_server(port: int):
    import viser
    with contextlib.redirect_stdout(io.StringIO()):     # viser's own URL box; ours says what is served
        server = viser.ViserServer(host=HOST, port=port, label="gcs view", verbose=False)
    if server.get_port() != port:        # taken between our check and viser's bind: viser moved on
        server.stop()
        raise UserError(f"--port: {HOST}:{port} is in use (another gcs view?)")
    return server


class ReplayControls:
    """Time slider, play/pause, speed. The slider is the replay's clock: playing advances it."""

    def __init__(self, server, duration_s: float):
        gui = server.gui
        self.slider = gui.add_slider("t (s)", min=0.0, max=max(duration_s, 0.1), step=0.1, initial_value=0.0,
                                     order=3)
        self.play = gui.add_button("Play", order=4)
        self.speed = gui.add_dropdown("speed", REPLAY_SPEEDS, initial_value="1x", order=5)
        self.playing = False
        self.duration_s = duration_s
        self._t = 0.0

        @self.play.on_click
        def _(_event) -> None:
            self.toggle()

        @self.slider.on_update
        def _(_event) -> None:
            self._t = float(self.slider.value)

    def toggle(self) -> None:
        if not self.playing and self._t >= self.duration_s:
            self._t = 0.0                # play at the end starts over
        self.playing = not self.playing
        self.play.label = "Pause" if self.playing else "Play"

    def advance(self, dt: float) -> float:
        if self.playing:
            self._t = min(self._t + dt * float(self.speed.value.rstrip("x")), self.duration_s)
            self.slider.value = round(self._t, 1)
            if self._t >= self.duration_s:
                self.toggle()
        return self._t


def serve(port: int, replay: str | None, endpoint: str, config_file: str | None,
          params: ViewParams = PARAMS, mission_of: str | None = None) -> int:
    if replay is not None:
        from gcs.view.replay import ReplayLog
        log = ReplayLog.load(replay)          # bad LOGDIR: one line, before anything is served
    check_port_free(port)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    server = start_server(port)
    source = mission = None
    try:
        scene, panel = FleetScene(server, params), TextPanel(server)
        if replay is not None:
            controls = ReplayControls(server, log.duration_s)
            what = f"replaying {replay} ({log.duration_s:.1f} s)"
        else:
            from gcs.view.live import LiveSource
            from gcs.view.mission_draw import MissionPanel
            source = LiveSource(endpoint, config_file, params)
            mission = MissionPanel(server, params, mission_of, fleet=scene)
            what = f"live from {endpoint}"
        print(f"gcs view: http://{HOST}:{port} ({what}; Ctrl-C to stop)", flush=True)
        period, table_every = 1.0 / params.update_hz, max(1, round(params.update_hz / params.table_hz))
        n, last = 0, time.monotonic()
        while not stop.is_set():
            now = time.monotonic()
            if replay is not None:
                frame = log.frame(controls.advance(now - last), params, controls.playing)
            else:
                frame = source.frame(now)
            last = now
            scene.draw(frame)
            panel.show(frame, table=n % table_every == 0)
            if mission is not None and n % table_every == 0:
                mission.update(frame)
            n += 1
            stop.wait(max(0.0, period - (time.monotonic() - now)))
    except KeyboardInterrupt:
        pass
    finally:
        if mission is not None:
            mission.close()
        if source is not None:
            source.close()
        server.stop()
    return 0
