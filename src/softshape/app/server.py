"""The browser app: a viser page that shows and drives an :class:`~softshape.app.model.AppModel`.

viser (the optional ``app`` extra) serves a three.js page and a websocket from this process;
the widgets call back here, the model computes, the scene is redrawn. Solves run on one
worker thread that always takes the newest request (a drag sends many), so the page never
queues up stale work.
"""

from __future__ import annotations

import importlib.util
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .._geometry import quaternion_from_matrix
from .._validation import SoftshapeError
from .model import AppModel, ForwardView, InverseView

__all__ = ["AppServer", "serve", "viser_available"]

# colours of the drawing (RGB); the tests find the robot by the rod colour
ROD_RGB = (235, 110, 20)
PH_EB_RGB = (70, 70, 70)
TARGET_RGB = (200, 30, 160)
PREDICTED_RGB = (20, 150, 70)
OBJECT_RGB = (120, 120, 120)


def viser_available() -> bool:
    """Whether viser can be imported."""
    return importlib.util.find_spec("viser") is not None


class _Latest:
    """A worker thread that runs the newest submitted job (older waiting ones are skipped)."""

    def __init__(self, on_error: Callable[[str], None]) -> None:
        self._job: Callable[[], None] | None = None
        self._cv = threading.Condition()
        self._on_error = on_error
        self._busy = False
        threading.Thread(target=self._run, name="softshape-app", daemon=True).start()

    def submit(self, job: Callable[[], None]) -> None:
        with self._cv:
            self._job = job
            self._cv.notify()

    def idle(self, timeout_s: float = 30.0) -> bool:
        """Wait until no job is waiting or running (tests, start-up)."""
        with self._cv:
            return self._cv.wait_for(lambda: self._job is None and not self._busy, timeout_s)

    def _run(self) -> None:
        while True:
            with self._cv:
                self._cv.wait_for(lambda: self._job is not None)
                job, self._job = self._job, None
                self._busy = True
            try:
                job()
            except SoftshapeError as exc:
                self._on_error(str(exc))
            except Exception as exc:  # a page must survive a failed solve
                self._on_error(f"{type(exc).__name__}: {exc}")
            finally:
                with self._cv:
                    self._busy = False
                    self._cv.notify_all()


def _mm(x: np.ndarray) -> str:
    return ", ".join(f"{v * 1e3:.1f}" for v in np.asarray(x).reshape(-1))


class AppServer:
    """A running app (see :func:`serve`): ``url``, the ``model``, :meth:`stop`."""

    def __init__(self, model: AppModel, *, host: str, port: int) -> None:
        import viser

        self.model = model
        self._lock = threading.RLock()
        self.server = viser.ViserServer(host=host, port=port, label="softshape", verbose=False)
        self.host, self.port = host, self.server.get_port()
        self.url = f"http://{host}:{self.port}"
        self._worker = _Latest(self._show_error)
        self._gui_robot: list[Any] = []
        self._cp_handles: list[Any] = []
        scene = self.server.scene
        self._groups = {g: scene.add_frame(f"/{g}", show_axes=False) for g in ("robot", "target")}
        self._groups["grasp"] = scene.add_frame("/grasp", show_axes=False, visible=False)
        self._build_static_gui()
        self._build_robot_gui()
        self.server.on_client_connect(lambda client: self._set_camera(client))

    # ------------------------------------------------------------------ layout
    def _build_static_gui(self) -> None:
        gui, m = self.server.gui, self.model
        with gui.add_folder("Robot"):
            self.robot_dd = gui.add_dropdown(
                "robot", options=m.robot_choices, initial_value=m.robot_key
            )
            self.robot_file = gui.add_text("robot file", initial_value="")
            load = gui.add_button("load robot file")
        self.robot_dd.on_update(lambda _: self._worker.submit(self._change_robot))
        load.on_click(lambda _: self._worker.submit(self._load_robot_file))
        with gui.add_folder("Grasp"):
            self.obj = gui.add_text("object", initial_value="mango", hint="ball, mango, CSV, photo")
            self.mm_px = gui.add_number("photo mm/px", initial_value=0.5, min=1e-6)
            plan = gui.add_button("plan grasp")
            self.grasp_md = gui.add_markdown("")
        plan.on_click(lambda _: self._worker.submit(self._plan_grasp))
        self.status_md = gui.add_markdown("")

    def _build_robot_gui(self) -> None:
        for h in self._gui_robot:
            h.remove()
        gui, m = self.server.gui, self.model
        r = m.robot
        with gui.add_folder("Forward: pressures and payload") as f1:
            self.sliders = []
            for i, c in enumerate(r.chambers):
                lo, hi = m.bounds_pa[i] / 1e3
                s = gui.add_slider(
                    f"{c.name or f'P{i + 1}'} [kPa]", min=lo, max=hi, step=0.1, initial_value=lo
                )
                s.on_update(lambda _: self._worker.submit(self._forward))
                self.sliders.append(s)
            self.payload = gui.add_slider("payload [g]", min=0, max=500, step=1, initial_value=0)
            self.payload.on_update(lambda _: self._worker.submit(self._forward))
            self.forward_md = gui.add_markdown("")
        with gui.add_folder("Inverse: drag the target") as f2:
            self.drag_cps = gui.add_checkbox("drag control points", initial_value=False)
            self.drag_cps.on_update(lambda _: self._worker.submit(self._show_cp_handles))
            reset = gui.add_button("target = PH-EB shape")
            reset.on_click(lambda _: self._worker.submit(self._reset_target))
            apply = gui.add_button("apply pressures to the sliders")
            apply.on_click(lambda _: self._worker.submit(self._apply_inverse))
            self.inverse_md = gui.add_markdown("drag the magenta tip handle")
        self._gui_robot = [f1, f2]
        self._draw_forward(m.forward_view)
        if m.inverse_view is not None:  # the robot's default target and its inverse
            self._draw_inverse(m.inverse_view)
        self._add_tip_handle()
        self._show_cp_handles()

    def _plane_frame(self) -> tuple[np.ndarray, bool]:
        """Rotation whose third column is the bending-plane normal (planar robots)."""
        r = self.model.robot
        t = np.asarray(r.base_tangent, dtype=np.float64)
        n = r.bending_plane_normal
        if n is None:
            a = np.eye(3)[int(np.argmin(np.abs(t)))]
            n = np.cross(t, a)
            planar = False
        else:
            planar = True
        n = np.asarray(n, dtype=np.float64) / np.linalg.norm(n)
        return np.column_stack([t, np.cross(n, t), n]), planar

    def _show(self, what: str) -> None:
        """Show the robot (with its target) or the grasp, and aim every client's camera."""
        grasp = what == "grasp"
        if self._groups["grasp"].visible == grasp:
            return
        self._groups["grasp"].visible = grasp
        self._groups["robot"].visible = self._groups["target"].visible = not grasp
        for client in self.server.get_clients().values():
            self._set_camera(client)

    def _set_camera(self, client: Any) -> None:
        if self._groups["grasp"].visible and self.model.grasp is not None:
            c = np.asarray(self.model.grasp.contour.points_m)
            lo, hi = c.min(axis=0), c.max(axis=0)
            mid = np.array([*(0.5 * (lo + hi)), 0.0])
            span = float(np.max(hi - lo))
            client.camera.up_direction = (0.0, 1.0, 0.0)
            client.camera.position = tuple(mid + np.array([0.0, 0.0, 2.6 * span]))
            client.camera.look_at = tuple(mid)
            return
        r = self.model.robot
        R, planar = self._plane_frame()
        L = r.length_m
        c = np.asarray(r.base_position_m) + 0.5 * L * R[:, 0] - 0.25 * L * R[:, 1]
        eye = c + 1.9 * L * (R[:, 2] if planar else (R[:, 2] + 0.6 * R[:, 1]))
        client.camera.up_direction = tuple(R[:, 0])
        client.camera.position = tuple(eye)
        client.camera.look_at = tuple(c)

    def _add_tip_handle(self) -> None:
        R, planar = self._plane_frame()
        tip = self.model.target_cp[-1, -1]
        self.tip = self.server.scene.add_transform_controls(
            "/target/tip",
            scale=0.25 * self.model.robot.length_m,
            disable_rotations=True,
            disable_axes=planar,
            active_axes=(True, True, not planar),
            depth_test=False,
            wxyz=tuple(quaternion_from_matrix(R)),
            position=tuple(tip),
        )
        self.tip.on_update(lambda _: self._worker.submit(self._drag_tip))

    def _show_cp_handles(self) -> None:
        for h in self._cp_handles:
            h.remove()
        self._cp_handles = []
        if not self.drag_cps.value:
            return
        R, planar = self._plane_frame()
        cp = self.model.target_cp
        for k in range(cp.shape[0]):
            for i in range(6):
                if (k == 0 and i < 2) or (k > 0 and i == 0) or (k == cp.shape[0] - 1 and i == 5):
                    continue  # the base pose is fixed; shared ends once; the tip has its own
                h = self.server.scene.add_transform_controls(
                    f"/target/cp_{k}_{i}",
                    scale=0.1 * self.model.robot.length_m,
                    disable_rotations=True,
                    disable_axes=planar,
                    active_axes=(True, True, not planar),
                    depth_test=False,
                    wxyz=tuple(quaternion_from_matrix(R)),
                    position=tuple(cp[k, i]),
                )
                h.on_update(
                    lambda _, k=k, i=i, h=h: self._worker.submit(
                        lambda: self._drag_cp(k, i, h.position)
                    )
                )
                self._cp_handles.append(h)

    # ------------------------------------------------------------------ drawing
    def _line(self, name: str, pts: np.ndarray, rgb: tuple, width: float) -> None:
        if pts is None or not np.all(np.isfinite(pts)):
            return
        self.server.scene.add_spline_catmull_rom(
            name, points=np.asarray(pts), thickness=width, color=rgb
        )

    def _draw_forward(self, fv: ForwardView) -> None:
        L = self.model.robot.length_m
        self._line("/robot/rod", fv.rod_m, ROD_RGB, 0.06 * L)
        self._line("/robot/ph_eb", fv.ph_eb_m, PH_EB_RGB, 0.015 * L)
        p = ", ".join(f"{v / 1e3:.1f}" for v in fv.pressures_pa)
        self.forward_md.content = (
            f"pressures: {p} kPa, payload {fv.payload_kg * 1e3:.0f} g  \n"
            f"tip (rod): {_mm(fv.rod_m[-1])} mm  \n"
            f"tip (PH-EB): {_mm(fv.ph_eb_m[-1])} mm  \n"
            f"PH-EB tip error: {fv.tip_gap_m * 1e3:.2f} mm  \n"
            f"rod solve: {'ok' if fv.success else 'FAILED: ' + fv.message}"
        )

    def _draw_inverse(self, iv: InverseView) -> None:
        L = self.model.robot.length_m
        self._line("/target/shape", iv.target_m, TARGET_RGB, 0.02 * L)
        self._line("/target/predicted", iv.predicted_m, PREDICTED_RGB, 0.03 * L)
        p = ", ".join(f"{v / 1e3:.2f}" for v in iv.pressures_pa)
        self.inverse_md.content = (
            f"inverse pressures: {p} kPa  \n"
            f"mean error {iv.sme_m * 1e3:.2f} mm, max {iv.max_error_m * 1e3:.2f} mm  \n"
            f"{'reached' if iv.success else 'not reached'}: {iv.message}"
        )

    def _show_error(self, text: str) -> None:
        self.status_md.content = f"**error:** {text}"

    # ------------------------------------------------------------------ actions
    def _forward(self) -> None:
        with self._lock:
            self._show("robot")
            p = np.array([s.value for s in self.sliders]) * 1e3
            fv = self.model.forward(p, payload_kg=self.payload.value * 1e-3)
            self._draw_forward(fv)
            self.status_md.content = ""

    def _drag_tip(self) -> None:
        with self._lock:
            self._show("robot")
            iv = self.model.move_tip(np.asarray(self.tip.position))
            self._draw_inverse(iv)
            for h in self._cp_handles:
                k, i = (int(v) for v in h.name.rsplit("_", 2)[1:])
                h.position = tuple(self.model.target_cp[k, i])

    def _drag_cp(self, k: int, i: int, position: Any) -> None:
        with self._lock:
            iv = self.model.move_control_point(k, i, np.asarray(position))
            self._draw_inverse(iv)
            self.tip.position = tuple(self.model.target_cp[-1, -1])

    def _reset_target(self) -> None:
        with self._lock:
            self.model.target_from_shape()
            self.tip.position = tuple(self.model.target_cp[-1, -1])
            self._show_cp_handles()
            self._draw_inverse(self.model.solve_inverse())

    def _apply_inverse(self) -> None:
        with self._lock:
            iv = self.model.inverse_view
            if iv is None:
                return
            for s, v in zip(self.sliders, iv.pressures_pa, strict=True):
                s.value = float(np.round(v / 1e3, 1))

    def _change_robot(self) -> None:
        with self._lock:
            if self.robot_dd.value == self.model.robot_key:
                return
            self._switch(self.robot_dd.value)

    def _load_robot_file(self) -> None:
        path = self.robot_file.value.strip()
        if not path:
            raise SoftshapeError("robot file: give the path of a robot file (.toml)")
        if not Path(path).is_file():
            raise SoftshapeError(f"robot file {path!r}: no such file")
        with self._lock:
            self._switch(path)
            self.robot_dd.options = self.model.robot_choices
            self.robot_dd.value = self.model.robot_key

    def _switch(self, robot: str) -> None:
        self.model.set_robot(robot)
        for name in ("/target/shape", "/target/predicted", "/grasp"):
            self.server.scene.remove_by_name(name)
        # the new robot is shown, also after a grasp had replaced the old one
        self._groups["grasp"] = self.server.scene.add_frame(
            "/grasp", show_axes=False, visible=False
        )
        self._groups["robot"].visible = self._groups["target"].visible = True
        self.tip.remove()
        self._build_robot_gui()
        for client in self.server.get_clients().values():
            self._set_camera(client)
        self.status_md.content = f"robot: {self.model.robot.name}"

    def _plan_grasp(self) -> None:
        with self._lock:
            plan = self.model.plan_grasp(self.obj.value, mm_per_px=self.mm_px.value)
        # the grasp is drawn in its object's frame (the contour in z = 0), instead of the robot
        L = self.model.robot.length_m
        off = np.zeros(3)
        c = np.asarray(plan.contour.points_m)
        c3 = np.column_stack([c, np.zeros(len(c))])
        self._line("/grasp/object", np.vstack([c3, c3[:1]]) + off, OBJECT_RGB, 0.02 * L)
        rows = []
        for f in plan.fingers:
            tag = "a" if f.side > 0 else "b"
            self._line(f"/grasp/desired_{tag}", f.desired_m + off, TARGET_RGB, 0.02 * L)
            self._line(f"/grasp/predicted_{tag}", f.predicted_m + off, PREDICTED_RGB, 0.04 * L)
            p = ", ".join(f"{v / 1e3:.1f}" for v in f.pressures_pa)
            rows.append(
                f"finger {f.side:+d}: {p} kPa, mean error {f.sme_m * 1e3:.2f} mm, max "
                f"{f.max_error_m * 1e3:.2f} mm ({'ok' if f.success else 'not reached'})"
            )
        self.grasp_md.content = f"{plan.object_name}: " + "  \n".join(rows)
        self._groups["grasp"].visible = False  # so that _show moves the cameras
        self._show("grasp")

    # ------------------------------------------------------------------ life
    def wait_idle(self, timeout_s: float = 60.0) -> bool:
        """Wait until the last request has been computed and drawn."""
        return self._worker.idle(timeout_s)

    def stop(self) -> None:
        """Stop serving."""
        self.server.stop()


def serve(robot: str | Path = "fea-1", *, host: str = "127.0.0.1", port: int = 8080) -> AppServer:
    """Start the app on ``http://host:port`` (returns at once; the server has its threads).

    Parameters
    ----------
    robot : str or Path
        The first robot: a built-in name or a robot file.
    host : str
        Address to listen on (default ``127.0.0.1``: this machine only).
    port : int
        TCP port (``0``: a free one).

    Returns
    -------
    AppServer
        ``url`` says where; :meth:`AppServer.stop` ends it.
    """
    if not viser_available():
        raise SoftshapeError("the app needs viser: pip install 'softshape[app]'")
    model = AppModel(robot)  # solves the default target: the solvers compile before the page
    return AppServer(model, host=host, port=port)
