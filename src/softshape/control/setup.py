"""Drivers and sensors from short specifications (``sim``, ``fake``, ``serial:PORT``,
``none``, ``sim``, ``motive:FILE.csv``, ``natnet://HOST``), as ``softshape run`` takes them."""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Any

import numpy as np

from .._validation import SoftshapeError
from ..io.motive import MotiveFormatError
from .drivers import DriverError
from .fake_device import FakeDevice
from .natnet import NatNetSensor
from .plant_process import ProcessPlantRobot
from .sensors import MotiveCsvSensor, SimulatedShapeSensor
from .serial_driver import SerialDriver  # pyserial is imported when a driver opens
from .simulated import SimulatedRobot

__all__ = ["make_driver", "make_sensor"]


def make_driver(
    spec: str,
    robot: Any,
    *,
    loads: Any,
    clock: Any,
    stack: contextlib.ExitStack,
    stiffness_scale: float = 1.0,
    psi_scale: float = 1.0,
    seed: int = 0,
    plant: str = "inline",
) -> Any:
    """The pressure driver of ``spec``, closed by ``stack``.

    Parameters
    ----------
    spec : str
        ``"sim"`` (simulated robot), ``"fake"`` (simulated microcontroller on a
        pseudo-terminal, needs pyserial) or ``"serial:PORT"``.
    robot : Robot
    loads : Loads
        Loads of the simulated plant.
    clock : clock
        The controller's clock; a simulated one is allowed with ``sim`` and ``fake`` only.
    stack : contextlib.ExitStack
    stiffness_scale, psi_scale : float
        Mismatch of the simulated plant (``sim`` only).
    seed : int
    plant : {"inline", "process"}
        Where the simulated plant is solved (``sim`` only): in the loop's process, or in a
        worker process (:class:`~softshape.control.plant_process.ProcessPlantRobot`, real
        clock only).

    Raises
    ------
    SoftshapeError
        Bad specification, or the port cannot be opened / the device does not answer.
    """
    simulated = bool(getattr(clock, "simulated", False))
    if plant not in ("inline", "process"):
        raise SoftshapeError(f"--sim-plant = {plant!r}: expected inline or process")
    if plant == "process" and (spec != "sim" or simulated):
        raise SoftshapeError(
            "--sim-plant process needs --driver sim and the real clock (not --sim-clock)"
        )
    if spec == "sim":
        cls = ProcessPlantRobot if plant == "process" else SimulatedRobot
        sim = cls(
            robot,
            loads=loads,
            stiffness_scale=stiffness_scale,
            psi_scale=psi_scale,
            clock=clock,
            seed=seed,
        )
        stack.callback(sim.close)
        return sim
    if stiffness_scale != 1.0 or psi_scale != 1.0:
        raise SoftshapeError("--mismatch and --psi-mismatch apply to --driver sim only")
    if simulated and spec != "fake":
        raise SoftshapeError("--sim-clock needs --driver sim or fake (hardware runs in real time)")
    if spec != "fake" and not (spec.startswith("serial:") and len(spec) > len("serial:")):
        raise SoftshapeError(
            f"--driver = {spec!r}: expected sim, fake or serial:PORT (e.g. serial:/dev/ttyACM0)"
        )
    bounds = robot.pressure_bounds_pa[:, 1]
    try:
        if spec == "fake":
            dev = FakeDevice(robot.n_chambers, max_pressure_pa=bounds, seed=seed, clock=clock)
            stack.enter_context(dev)
            # on a simulated clock the link's deadlines stay real: generous ones, so that a
            # loaded machine does not change the run
            port, timeout = dev.port, (0.5 if simulated else 0.005)
        else:
            port, timeout = spec[len("serial:") :], 0.005
        drv = SerialDriver(
            port, n_channels=robot.n_chambers, max_pressure_pa=bounds, timeout_s=timeout
        )
    except ImportError as exc:
        raise SoftshapeError(str(exc)) from None
    except DriverError as exc:
        raise SoftshapeError(f"--driver = {spec!r}: {exc}") from None
    stack.callback(drv.close)
    return drv


def make_sensor(
    spec: str | None,
    robot: Any,
    driver: Any,
    *,
    markers: list[str] | None = None,
    arc_lengths_m: np.ndarray | None = None,
    motive_types: tuple[str, ...] = ("Marker",),
    rotation: object = None,
    translation_m: object = None,
    seed: int = 0,
    stack: contextlib.ExitStack | None = None,
) -> Any:
    """The shape sensor of ``spec`` (``None``: ``sim`` with a simulated driver, else none).

    ``"sim"`` observes a driver that knows its plant (a simulated robot); ``"motive:FILE"``
    replays an OptiTrack Motive export (``markers`` base to tip, at ``arc_lengths_m``, the
    positions of the columns of type ``motive_types``); ``"natnet://HOST[:PORT][?...]"``
    streams live from Motive (:class:`~softshape.control.natnet.NatNetSensor`, closed by
    ``stack``). ``rotation`` and ``translation_m`` are the Motive-to-world transform of both
    (defaults: the sensors').

    Raises
    ------
    SoftshapeError
        Bad specification, a missing or unreadable file.
    """
    observable = callable(getattr(driver, "true_points", None)) and hasattr(driver, "clock")
    if spec is None:
        spec = "sim" if observable else "none"
    if spec == "none":
        return None
    if spec == "sim":
        if not observable:
            raise SoftshapeError(
                "--sensor sim needs --driver sim (it observes the simulated plant)"
            )
        return SimulatedShapeSensor(driver, seed=seed)
    if spec.startswith("motive:") and len(spec) > len("motive:"):
        try:
            return MotiveCsvSensor(
                spec[len("motive:") :],
                robot,
                markers=markers,
                arc_lengths_m=arc_lengths_m,
                types=motive_types,
                rotation=rotation,
                translation_m=translation_m,
            )
        except OSError as exc:
            where = str(Path(exc.filename).resolve()) if exc.filename else spec[len("motive:") :]
            raise SoftshapeError(
                f"--sensor = {spec!r}: cannot read the Motive take {where!r}: {exc.strerror or exc}"
            ) from None
        except MotiveFormatError as exc:
            hint = (
                " (choose the column types with --motive-types)"
                if "types in the file" in str(exc)
                else ""
            )
            raise SoftshapeError(f"--sensor = {spec!r}: {exc}{hint}") from None
    if spec.startswith("natnet://"):
        sensor = NatNetSensor(
            spec,
            robot,
            markers=markers,
            arc_lengths_m=arc_lengths_m,
            rotation=rotation,
            translation_m=translation_m,
        )
        if stack is not None:
            stack.callback(sensor.close)
        return sensor
    raise SoftshapeError(
        f"--sensor = {spec!r}: expected none, sim, motive:FILE.csv or natnet://HOST[:PORT]"
    )
