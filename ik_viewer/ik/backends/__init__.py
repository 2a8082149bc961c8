"""Backends of the solver loop (:mod:`ik_viewer.ik.loop`): evaluation, Jacobian, update.

* :class:`FloatBackend`: one effector, ``dls``, plain Python floats. The
  interactive hot path: for the tens of DOFs of a real body, small numpy
  calls (about a microsecond each) would cost more than the arithmetic.
* :class:`ArrayBackend`: one problem, any method and any number of
  effectors, numpy linear algebra over the generated kernel's or the numpy
  evaluator's Jacobian.
* :class:`LaneBackend`: many problems on one chain at once (for example the
  frames of a clip), numpy arrays with a leading lane axis; the lane values
  of the loop are arrays.

A backend owns the problem's data (targets, weights, limits, the middle of
the ranges) and applies the rules the loop hands it (``λ``, the bias gain,
the active set, the step scale); every decision stays in the loop.
"""

from ik_viewer.ik.backends.array import POLE_DAMPING, POLE_MAX_STEP, POLE_MERIT_WEIGHT, ArrayBackend
from ik_viewer.ik.backends.base import LIMIT_SNAP, PUSH_TOLERANCE, Evaluator, Limits, NumpyProblem
from ik_viewer.ik.backends.float import FloatBackend
from ik_viewer.ik.backends.lane import SUBSET_FRACTION, LaneBackend
from ik_viewer.ik.linalg import (
    CHOLESKY_LANES,
    SINGULAR_DAMPING,
    dls_damping,
    dls_step,
    lane_solve,
    method_step,
    pinv_step,
    sdls_step,
    weighted_step,
)

__all__ = [
    "CHOLESKY_LANES",
    "LIMIT_SNAP",
    "POLE_DAMPING",
    "POLE_MAX_STEP",
    "POLE_MERIT_WEIGHT",
    "PUSH_TOLERANCE",
    "SINGULAR_DAMPING",
    "SUBSET_FRACTION",
    "ArrayBackend",
    "Evaluator",
    "FloatBackend",
    "LaneBackend",
    "Limits",
    "NumpyProblem",
    "dls_damping",
    "dls_step",
    "lane_solve",
    "method_step",
    "pinv_step",
    "sdls_step",
    "weighted_step",
]
