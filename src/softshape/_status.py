"""Status codes of every softshape solver: one IntEnum per solver, one table.

Every result object carries ``success`` (bool), ``status`` (one of these enums; an
``IntEnum`` compares equal to its integer code) and ``message`` (human-readable, says why).
``0`` always means success. The table of all codes is in ``docs/results.md``.
"""

from __future__ import annotations

from enum import IntEnum

__all__ = [
    "CalibrationStatus",
    "ContactGraspStatus",
    "ContactStatus",
    "FitStatus",
    "GraspStatus",
    "InverseStatus",
    "RodStatus",
    "RunStatus",
    "SweepStatus",
]


class RodStatus(IntEnum):
    """Outcome of a rod statics solve (:func:`softshape.mechanics.solve_statics`)."""

    #: converged to a stable equilibrium
    CONVERGED = 0
    #: iteration limit reached
    ITERATION_LIMIT = 1
    #: Newton iteration or continuation stalled
    STALLED = 2
    #: non-finite values or a singular Jacobian
    NUMERICAL_FAILURE = 3
    #: only an unstable equilibrium was found
    UNSTABLE = 4


class InverseStatus(IntEnum):
    """Outcome of an inverse solve (``robot.inverse``)."""

    #: target reached within the tolerance
    REACHED = 0
    #: a section's curvature is not reachable within the pressure bounds
    UNREACHABLE = 1
    #: the rod solve of the predicted shape failed
    PREDICTION_FAILED = 2
    #: the predicted shape misses the target by more than the tolerance
    MISSED_TOLERANCE = 3
    #: the least-squares solve did not converge
    NOT_CONVERGED = 4


class SweepStatus(IntEnum):
    """Outcome of a sweep run (:func:`softshape.sweeps.run_sweep`)."""

    #: every chunk evaluated and stored
    COMPLETE = 0
    #: interrupted (signal or keyboard) before the end; the store can be resumed
    INTERRUPTED = 1
    #: some chunks are missing from the store
    INCOMPLETE = 2


class CalibrationStatus(IntEnum):
    """Outcome of a calibration (:func:`softshape.calibration.calibrate`).

    Identifiability and model-misfit warnings do not change the status: they are in the
    result's message and its ``identifiable`` flags.
    """

    #: the optimiser converged (scipy's gradient, cost or step criterion) and every rod solve
    #: at the solution converged
    CONVERGED = 0
    #: the optimiser spent its evaluation budget (``max_nfev``) before converging
    EVALUATION_LIMIT = 1
    #: the rod solve of some experiment did not converge at the fitted parameters
    ROD_SOLVE_FAILED = 2
    #: no parameter has any effect on the markers of these experiments: nothing was fitted
    NO_EFFECT = 3
    #: the optimiser stopped on an error of its own (scipy ``least_squares`` status -1)
    OPTIMIZER_FAILED = 4
    #: no parameter set within the bounds explains the data (forced: ``force=True``)
    UNEXPLAINED = 5


class GraspStatus(IntEnum):
    """Outcome of a grasp plan (:func:`softshape.planning.grasp.plan_grasp`), per finger and
    for the plan (the plan's is the first failing finger's)."""

    #: the finger (both fingers) reaches its desired shape within the tolerance
    PLANNED = 0
    #: the contour's curvature along a finger is beyond the finger's reach (object too small
    #: or too sharp, or a concave part)
    UNREACHABLE = 1
    #: the finger's inverse solve failed otherwise (missed tolerance, no convergence, failed
    #: prediction): see the finger's message
    INVERSE_FAILED = 2


class RunStatus(IntEnum):
    """Outcome of a control run (:meth:`softshape.control.Controller.run`, ``RunSummary``).

    ``STOPPED``, ``WATCHDOG``, ``DRIVER_FAILURE`` and ``EXCEPTION`` are emergency stops: the
    chambers were vented. ``TARGETS_HELD`` ran to its end like ``COMPLETED``, but did not
    follow its whole trajectory.
    """

    #: the run reached its end (duration, then the end ramp or vent, or the hold)
    COMPLETED = 0
    #: stopped on request: SIGINT / SIGTERM or ``Controller.request_stop``
    STOPPED = 1
    #: the loop stalled for longer than the watchdog deadline
    WATCHDOG = 2
    #: the driver failed: no acknowledgement within the deadline, device fault, protocol error
    #: or closed link
    DRIVER_FAILURE = 3
    #: an exception in the loop (re-raised by ``Controller.run``)
    EXCEPTION = 4
    #: the run reached its end, but held its last safe command for some cycles: targets of
    #: the trajectory were invalid (out of reach within the pressure bounds, non-finite or
    #: rejected by the inverse); the message says how many and the messages why
    TARGETS_HELD = 5
    #: the shape sensor gave too many implausible measurements in a row (plausibility gate)
    IMPLAUSIBLE_MEASUREMENT = 6


class FitStatus(IntEnum):
    """Outcome of a PH-spline fit (:func:`softshape.curves.fit_ph`)."""

    #: every least-squares stage converged (ftol, xtol or gtol met), or the data are straight
    CONVERGED = 0
    #: a least-squares stage spent its residual evaluations (``max_nfev``) before converging
    EVALUATION_LIMIT = 1
    #: the least-squares solver failed (improper input or a linear-algebra error)
    SOLVER_FAILED = 2


class ContactStatus(IntEnum):
    """Outcome of a contact statics solve (:func:`softshape.mechanics.solve_contact_statics`)."""

    #: contact equilibrium: no penetration, compressive contact forces, closed gaps
    CONVERGED = 0
    #: the budget of Newton iterations on the contact forces was spent
    ITERATION_LIMIT = 1
    #: Newton on the contact forces stalled (no step reduced the gaps)
    NOT_CONVERGED = 2
    #: a rod solve (with or without contact forces) failed
    ROD_FAILED = 3
    #: the iteration ended but the rod still penetrates an obstacle beyond the tolerance
    PENETRATION = 4


class ContactGraspStatus(IntEnum):
    """Outcome of a grasp with contact (:func:`softshape.planning.contact_grasp.press_grasp`)."""

    #: both fingers press on the object and the grasp holds it (or no hold check was asked)
    HOLDS = 0
    #: the friction cones cannot resist the object's weight and the stated disturbance
    SLIPS = 1
    #: a finger's contact solve failed (see the finger's message)
    CONTACT_FAILED = 2
    #: the requested grip force is beyond the chambers' pressure bounds
    GRIP_UNREACHABLE = 3
    #: the shape-matching grasp plan has no pressures to press with
    PLAN_FAILED = 4
