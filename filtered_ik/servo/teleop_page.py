"""The teleoperation page: a viser server showing the arm, a target gizmo and the servo's state.

The page (served by viser; its client ships in the viser wheel, nothing is fetched from the
network) has:

- the arm (:class:`~filtered_ik.servo.teleop_arm.ArmDrawing`) and a tip frame;
- a transform gizmo at the target: drag it to move the target (position and orientation);
- **Target** inputs: ``x``, ``y``, ``z`` [m] of the target position and a "go to x, y, z"
  button that sends them (staged, so typing "0.45" never sends the 0 on the way; the robust
  path for scripts and tests), a "target = tip" button and the keyboard jog step; keys
  i/k, j/l, u/o jog the target by ± one step along x, y, z;
- **Twist** buttons ±x, ±y, ±z: while one is held the browser streams a twist at 30 Hz
  (speed set beside them); releasing it ends the stream and the arm holds where it got to;
- a **Controller** dropdown that switches the servo's controller live;
- a **Status** readout: servo status, σ_min, tip position, tip-target distance, per-joint
  |q̇|/limit bars, the session's peak |q̇|/limit, latency;
- a **Save log** button (only with a save folder given on the command line).

Every control event is accepted only from a connection that passed the
:class:`~filtered_ik.servo.teleop_access.AccessPolicy` check (token, Host, Origin).
"""

from __future__ import annotations

import contextlib
import importlib
import io
import threading
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import FilteredIKError, TeleopError
from .teleop_access import POLICY_VIOLATION, AccessPolicy, check_bind_host, is_loopback
from .teleop_arm import ArmDrawing

if TYPE_CHECKING:
    from .teleop import TeleopReadout, TeleopSession

TWIST_HZ = 30.0
"""Rate at which a held twist button sends [Hz] (the browser's own timer: a dead-man switch)."""

#: Hotkeys that jog the target: key → (axis, sign). W/A/S/D/Q/E move viser's camera.
JOG_KEYS: dict[str, tuple[int, float]] = {
    "I": (0, 1.0),
    "K": (0, -1.0),
    "J": (1, 1.0),
    "L": (1, -1.0),
    "U": (2, 1.0),
    "O": (2, -1.0),
}


def _fmt_vec(v: np.ndarray, digits: int = 4) -> str:
    return " ".join(f"{x:+.{digits}f}" for x in np.asarray(v, dtype=float))


class TeleopPage:
    """Serve ``session`` on ``host``:``port`` (0: a random free port) until :meth:`close`.

    Args:
        session: The servo session the page drives.
        host: Address to bind; non-loopback only with ``allow_remote``.
        port: TCP port; 0 picks a free one.
        allow_remote: Allow a non-loopback ``host`` (the token still applies).
        refresh_hz: Readout and drawing updates per second [Hz].
        keepalive_hz: Re-sends of the current target per second while a controlling page
            is connected [Hz]; the servo's watchdog stops the arm when they stop (page closed).
    """

    def __init__(
        self,
        session: TeleopSession,
        *,
        host: str = "127.0.0.1",
        port: int = 0,
        allow_remote: bool = False,
        refresh_hz: float = 10.0,
        keepalive_hz: float = 50.0,
    ) -> None:
        check_bind_host(host, allow_remote)
        try:
            import viser
        except ImportError as exc:
            raise TeleopError("the teleoperation page needs viser: pip install 'filtered-ik[teleop]'") from exc
        self.session = session
        self.host = host
        self.refresh_period = 1.0 / refresh_hz
        self.keepalive_period = 1.0 / keepalive_hz
        with contextlib.redirect_stdout(io.StringIO()):  # viser's banner shows a URL without the token
            self.server = viser.ViserServer(host=host, port=port, label="filtered-ik teleop", verbose=False)
        self.policy = AccessPolicy(self.server.get_port(), loopback_only=is_loopback(host))
        self._authorised: set[int] = set()
        self.refused = 0
        """Connections closed by the access check."""
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._notice = ("", 0.0)
        self._sent: dict[tuple[int, str], Any] = {}
        self._drawn_q: np.ndarray | None = None
        self._shown_target = np.full(3, np.nan)
        self._thread: threading.Thread | None = None
        try:
            self._install_gate()
            self._build_scene()
            self._build_gui()
        except BaseException:
            self.server.stop()
            raise

    # -- access ----------------------------------------------------------------------------
    def _install_gate(self) -> None:
        """Close every websocket that fails the policy before it exchanges a message.

        viser has no public hook for the handshake: this reads its websocket server's live
        connections (viser 1.1's ``_websock_server._live_connections``) and fails closed (the
        page refuses to start) if that internal is missing.
        """
        ws = getattr(self.server, "_websock_server", None)
        live = getattr(ws, "_live_connections", None)
        if ws is None or not isinstance(live, dict):
            raise TeleopError(
                "this viser version hides its connections: the teleop page cannot check who connects "
                "and refuses to serve. Install the tested version: pip install 'viser>=1.1,<1.2'"
            )
        policy = self.policy

        async def gate(conn: Any) -> None:
            connection = live.get(conn.client_id)
            request = getattr(connection, "request", None)
            reason: str | None = "no handshake request"
            if request is not None:
                reason = policy.refusal(str(request.path), request.headers)
            if reason is not None:
                self.refused += 1
                if connection is not None:
                    await connection.close(POLICY_VIOLATION, reason[:120])
                return
            with self._lock:
                self._authorised.add(int(conn.client_id))

        async def forget(conn: Any) -> None:
            with self._lock:
                self._authorised.discard(int(conn.client_id))

        ws.on_client_connect(gate)
        ws.on_client_disconnect(forget)
        if live:  # connected in the moment between listening and the gate: fail closed
            raise TeleopError(
                "a client connected to the teleop port before its access check was installed; "
                "refusing to serve (start again; something on this machine may be scanning ports)"
            )
        # viser's "share" button tunnels the server to a public relay: not for a robot.
        with contextlib.suppress(ImportError, AttributeError, AssertionError, KeyError):
            ws.unregister_handler(importlib.import_module("viser._messages").ShareUrlRequest)
        self.server.gui.configure_theme(show_share_button=False, control_width="medium")

    def authorised(self, client_id: int | None) -> bool:
        """``client_id`` is a connection that passed the access check."""
        with self._lock:
            return client_id is not None and client_id in self._authorised

    @property
    def controlling_clients(self) -> int:
        """Connections that passed the access check and are still open."""
        with self._lock:
            return len(self._authorised)

    @property
    def url(self) -> str:
        """The page's URL, token included."""
        return self.policy.page_url(self.host)

    # -- scene -----------------------------------------------------------------------------
    def _build_scene(self) -> None:
        s = self.session
        scene = self.server.scene
        scene.set_up_direction("+z")
        # no shadows, no environment map: the page must stay live in software WebGL too
        scene.configure_default_lights(True, cast_shadow=False)
        scene.configure_environment_map(None)
        scene.add_light_ambient("/ambient", intensity=1.2)
        scene.add_grid("/grid", width=2.0, height=2.0, cell_size=0.1)
        self.arm = ArmDrawing(self.server, s.robot, "/arm")
        r = s.readout()
        self.arm.update(r.q)
        self.tip_frame = scene.add_frame(
            "/tip", axes_length=0.08, axes_radius=0.004, position=r.tip, wxyz=r.tip_wxyz
        )
        self.gizmo = scene.add_transform_controls(
            "/target", scale=0.18, position=r.target, wxyz=r.target_wxyz, depth_test=False
        )
        self.gizmo.on_update(self._on_gizmo)
        cam = self.server.initial_camera
        cam.look_at = (0.3, 0.0, 0.35)
        cam.position = (1.35, -1.05, 0.95)

    # -- GUI -------------------------------------------------------------------------------
    def _build_gui(self) -> None:
        gui = self.server.gui
        s = self.session
        r = s.readout()
        with gui.add_folder("Target"):
            self.in_x = gui.add_number("target x [m]", float(r.target[0]), step=0.001)
            self.in_y = gui.add_number("target y [m]", float(r.target[1]), step=0.001)
            self.in_z = gui.add_number("target z [m]", float(r.target[2]), step=0.001)
            for h in (self.in_x, self.in_y, self.in_z):
                h.on_update(self._on_staged)
            self.go = gui.add_button("go to x, y, z")
            self.go.on_click(self._on_go)
            self.out_staged = gui.add_text("inputs [m]", _fmt_vec(r.target, 5), disabled=True)
            self.out_target = gui.add_text("target [m]", _fmt_vec(r.target, 5), disabled=True)
            self.to_tip = gui.add_button("target = tip")
            self.to_tip.on_click(self._on_to_tip)
            self.jog_step = gui.add_number(
                "jog step [m] (keys i/k j/l u/o)", 0.005, min=0.0005, max=0.05, step=0.0005
            )
        with gui.add_folder("Twist (hold a button)"):
            self.twist_speed = gui.add_number("speed [m/s]", 0.05, min=0.005, max=0.5, step=0.005)
            for axis, name in enumerate("xyz"):
                for sign in (1.0, -1.0):
                    button = gui.add_button(f"{'+' if sign > 0 else '−'}{name}")
                    button.on_hold(self._twist_handler(axis, sign), callback_hz=TWIST_HZ)
        with gui.add_folder("Controller"):
            self.controller = gui.add_dropdown("controller", s.controllers, initial_value=s.controller_name)
            self.controller.on_update(self._on_controller)
        with gui.add_folder("Status"):
            self.out_status = gui.add_text("status", r.status, disabled=True)
            self.out_sigma = gui.add_text("σ_min", f"{r.sigma_min:.4g}", disabled=True)
            self.out_tip = gui.add_text("tip [m]", _fmt_vec(r.tip, 5), disabled=True)
            self.out_error = gui.add_text("|tip − target| [mm]", f"{1e3 * r.error:.2f}", disabled=True)
            self.out_peak = gui.add_text("peak |q̇|/limit", f"{r.peak_speed_ratio:.3f}", disabled=True)
            self.out_speed = gui.add_text("|q̇|/limit", _fmt_vec(r.speed_ratio, 3), disabled=True)
            self.out_latency = gui.add_text("latency [ms]", "", disabled=True)
            self.out_clock = gui.add_text("last command [unix s]", "", disabled=True)
            self.bars = [gui.add_progress_bar(0.0, color="blue") for _ in range(s.robot.dof)]
        with gui.add_folder("Log"):
            self.save = gui.add_button("save log", disabled=s.save_dir is None)
            self.save.on_click(self._on_save)
            hint = "start with --save-dir DIR to enable" if s.save_dir is None else str(s.save_dir)
            self.saved = gui.add_text("saved", hint, disabled=True)
        for key, (axis, sign) in JOG_KEYS.items():
            cmd = gui.add_command(f"jog {'xyz'[axis]}{'+' if sign > 0 else '−'}", hotkey=key)
            cmd.on_trigger(self._jog_handler(axis, sign))

    # -- events (viser's threads) -----------------------------------------------------------
    def _notify(self, text: str, seconds: float = 4.0) -> None:
        """Show ``text`` in the status field for ``seconds`` [s]."""
        self._notice = (text, time.monotonic() + seconds)
        self.out_status.value = text

    def _submit(self, position: np.ndarray, wxyz: np.ndarray | None, received: float, gizmo: bool = True) -> None:
        try:
            self.session.set_target(position, wxyz, received=received)
        except FilteredIKError as exc:  # bad number from the page: show it, keep the last target
            self._notify(f"refused: {exc}")
            return
        self._show_target(gizmo)

    def _show_target(self, gizmo: bool = True) -> None:
        """Put the session's target into the inputs, the readouts and (unless the gizmo itself
        moved it) the gizmo: server-side assignments, which no callback takes for a command."""
        p, wxyz = self.session.target
        with self._lock:
            self._shown_target = p
        text = _fmt_vec(p, 5)
        with self.server.atomic():
            self.in_x.value, self.in_y.value, self.in_z.value = (float(v) for v in p)
            self.out_staged.value = self.out_target.value = text
            self._sent[(id(self.out_target), "value")] = text
            if gizmo:
                self.gizmo.position = p
                self.gizmo.wxyz = wxyz

    def _staged(self) -> np.ndarray:
        return np.array([self.in_x.value, self.in_y.value, self.in_z.value], dtype=float)

    def _on_staged(self, event: Any) -> None:
        """An input changed: show what the server holds (viser's client sends at most one GUI
        message per 50 ms and keeps only the newest, so scripts wait for this echo)."""
        if self.authorised(event.client_id):
            self.out_staged.value = _fmt_vec(self._staged(), 5)

    def _on_go(self, event: Any) -> None:
        if not self.authorised(event.client_id):
            return  # our own assignment (client None) or an unchecked connection
        received = time.time()
        self._submit(self._staged(), None, received)

    def _on_gizmo(self, event: Any) -> None:
        if not self.authorised(event.client_id):
            return
        received = time.time()
        self._submit(np.asarray(self.gizmo.position, float), np.asarray(self.gizmo.wxyz, float), received, False)

    def _on_to_tip(self, event: Any) -> None:
        if not self.authorised(event.client_id):
            return
        r = self.session.readout()
        self._submit(r.tip, r.tip_wxyz, time.time())

    def _jog_handler(self, axis: int, sign: float) -> Any:
        def jog(event: Any) -> None:
            if not self.authorised(event.client_id):
                return
            p, wxyz = self.session.target
            step = np.zeros(3)
            step[axis] = sign * float(self.jog_step.value)
            self._submit(p + step, wxyz, time.time())

        return jog

    def _twist_handler(self, axis: int, sign: float) -> Any:
        def twist(event: Any) -> None:
            if not self.authorised(event.client_id):
                return
            v = np.zeros(6)
            v[axis] = sign * float(self.twist_speed.value)
            try:
                self.session.twist(v)
            except FilteredIKError as exc:
                self._notify(f"refused: {exc}")

        return twist

    def _on_controller(self, event: Any) -> None:
        if not self.authorised(event.client_id):
            return
        try:
            self.session.switch_controller(str(self.controller.value))
        except FilteredIKError as exc:
            self._notify(f"refused: {exc}")
            self.controller.value = self.session.controller_name

    def _on_save(self, event: Any) -> None:
        if not self.authorised(event.client_id):
            return
        try:
            self.saved.value = str(self.session.save())
        except FilteredIKError as exc:
            self.saved.value = f"not saved: {exc}"

    # -- refresh loop ----------------------------------------------------------------------
    def _put(self, handle: Any, attr: str, value: Any) -> None:
        """Set ``handle.attr`` only when it changes (each change is a message to every page)."""
        key = (id(handle), attr)
        if self._sent.get(key) != value:
            self._sent[key] = value
            setattr(handle, attr, value)

    def refresh(self, r: TeleopReadout | None = None) -> None:
        """Push the session's state to the page once (only what changed)."""
        r = self.session.readout() if r is None else r
        notice, until = self._notice
        status = f"{r.status} · {r.controller}" + (f" · {r.fault}" if r.fault else "")
        with self.server.atomic():
            if self._drawn_q is None or float(np.max(np.abs(r.q - self._drawn_q))) > 1e-5:
                self._drawn_q = r.q.copy()
                self.arm.update(r.q)
                self.tip_frame.position = r.tip
                self.tip_frame.wxyz = r.tip_wxyz
            self._put(self.out_status, "value", notice if time.monotonic() < until else status)
            self._put(self.out_sigma, "value", f"{r.sigma_min:.4g}")
            self._put(self.out_tip, "value", _fmt_vec(r.tip, 5))
            self._put(self.out_error, "value", f"{1e3 * r.error:.2f}")
            self._put(self.out_peak, "value", f"{r.peak_speed_ratio:.3f}")
            self._put(self.out_speed, "value", _fmt_vec(r.speed_ratio, 2))
            if r.latency is not None:
                self._put(self.out_latency, "value", f"{1e3 * r.latency:.1f}")
            if r.received:
                self._put(self.out_clock, "value", f"received {r.received:.4f} applied {r.applied:.4f}")
            self._put(self.out_target, "value", _fmt_vec(r.target, 5))  # a twist's target while streaming
            with self._lock:
                shown = self._shown_target
            if not self.session.twisting and not np.array_equal(self.session.target[0], shown):
                self._show_target()  # the target moved without a page event (a twist ended)
            for bar, ratio in zip(self.bars, r.speed_ratio, strict=True):
                self._put(bar, "value", float(round(np.clip(100.0 * ratio, 0.0, 100.0))))
                self._put(bar, "color", "red" if ratio > 0.999 else ("orange" if ratio > 0.8 else "blue"))

    def serve(self, duration: float | None = None) -> None:
        """Refresh the page and keep the target alive until :meth:`close` or ``duration`` [s]."""
        end = None if duration is None else time.monotonic() + duration
        next_refresh = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if end is not None and now >= end:
                return
            if self.controlling_clients:
                self.session.keep_alive()
            if now >= next_refresh:
                self.refresh()
                next_refresh = now + self.refresh_period
            self._stop.wait(self.keepalive_period)

    def start(self) -> None:
        """Run :meth:`serve` in a background thread."""
        self._thread = threading.Thread(target=self.serve, name="teleop-page", daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Stop the refresh loop and the server."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.server.stop()

    def __enter__(self) -> TeleopPage:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
