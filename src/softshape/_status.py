"""Status codes of every softshape solver: one IntEnum per solver, one table.

Every result object carries ``success`` (bool), ``status`` (one of these enums; an
``IntEnum`` compares equal to its integer code) and ``message`` (human-readable, says why).
``0`` always means success. The table of all codes is in ``docs/results.md``.
"""

from __future__ import annotations

from enum import IntEnum

__all__ = ["FitStatus", "InverseStatus", "RodStatus", "SweepStatus"]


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


class FitStatus(IntEnum):
    """Outcome of a PH-spline fit (:func:`softshape.curves.fit_ph`)."""

    #: every least-squares stage converged (ftol, xtol or gtol met), or the data are straight
    CONVERGED = 0
    #: a least-squares stage spent its residual evaluations (``max_nfev``) before converging
    EVALUATION_LIMIT = 1
    #: the least-squares solver failed (improper input or a linear-algebra error)
    SOLVER_FAILED = 2
