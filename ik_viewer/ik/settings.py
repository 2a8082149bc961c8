"""Solver settings and results: small frozen value types."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from ik_viewer.errors import SettingsError
from ik_viewer.model.skeleton import Pose

METHODS = ("pinv", "dls", "sdls")
REASONS = ("converged", "max_iterations", "stalled", "singular")


def _check(ok: bool, message: str) -> None:
    if not ok:
        raise SettingsError(message)


def positive_value(what: str, name: str, v: object) -> float:
    """``v`` as a finite float > 0 (a bone's weight or stiffness), or a :class:`SettingsError` naming it."""
    try:
        fv = float(v)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise SettingsError(f"{what} of {name!r} must be a number > 0, got {v!r}") from None
    if not (fv > 0.0 and math.isfinite(fv)):
        raise SettingsError(f"{what} of {name!r} must be > 0, got {v}")
    return fv


def _is_int(v: object) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


@dataclass(frozen=True)
class IKSettings:
    """Solver settings, validated on construction.

    The defaults are tuned for interactive dragging: full Gauss-Newton steps
    (``step=1``) with error-scaled damping, so a warm-started solve usually
    finishes in one to three iterations.

    Attributes:
        method: ``"pinv"`` (the original ``Jᵀ(JJᵀ)⁻¹``), ``"dls"`` (damped least
            squares, the default) or ``"sdls"`` (selectively damped least
            squares, Buss and Kim 2005).
        step: Fraction of the computed update applied per iteration, in (0, 1].
            The original framework used 0.1.
        epsilon: Convergence tolerance on the largest effector distance, in file
            length units. The original framework used 1e-3.
        max_iterations: Iteration budget of one solve, restarts included, >= 1.
        damping: ``dls`` only: dimensionless factor ``d`` of the error-scaled
            damping ``λ = d · |e|``, where ``|e|`` is the (weighted) error norm in
            file units. Damping fades as the effector closes in (fast final
            convergence) and grows when the target is out of reach (no jitter).
        limits: Honour the ASF joint limits.
        root_translation: Let the root translation DOFs move too (the chain
            must then reach the root).
        max_joint_step: Largest change of any one DOF per iteration, in radians
            (file units for root translation); also the ``γ_max`` of ``sdls``.
        limit_bias: With limits on, the gain ``κ`` of a secondary task in the
            Jacobian's null space that pulls each limited DOF towards the middle
            of its range, ``z = κ (θ_mid − θ)`` per iteration, in [0, 1]; 0 turns
            it off. It keeps limbs from folding into a limit on the wrong side of
            a straight (singular) joint, where no first-order step can get out.
        restarts: Re-seeds allowed when a solve stalls short of a target that
            is within the chain's reach (for example stuck at joint limits).
        stall_tolerance: An iteration that lowers the error by less than
            ``stall_tolerance · min(error, reach)`` counts as slow (``reach``:
            the chain's summed bone length; relative to the error near the
            target, to the reach far from it or out of reach).
        stall_iterations: This many slow iterations in a row end an attempt.
        seed: Seed of the re-seeding random generator; solves are deterministic.
        orientation_weight: What one radian of an orientation target's error
            weighs against a position error, in metres per radian (converted to
            file units with the skeleton's scale, :func:`~ik_viewer.metres_per_unit`): the
            orientation rows are ``w_o·a_i``, the error ``w_o·|ω|`` is compared
            with ``epsilon``. 0.1 m/rad: one radian counts as 10 cm (about a
            hand's length), so ``epsilon`` of 1e-3 CMU units is about 0.03°.
        spine_stiffness: Default stiffness of the spine bones
            (:func:`~ik_viewer.ik.stiffness.spine_bones`), >= 1 (1: as stiff as
            every other DOF). A DOF of stiffness ``k`` gets ``1/k`` of the
            update it would otherwise get: one weighted least-squares solve with
            the stiff columns scaled by ``1/√k``, so a hand drag moves the arm
            and barely the spine. A move longer than 0.3 of the chain's reach
            fades it (:func:`~ik_viewer.ik.stiffness.faded`): a long reach bends
            the torso.
    """

    method: str = "dls"
    step: float = 1.0
    epsilon: float = 1e-3
    max_iterations: int = 100
    damping: float = 0.3
    limits: bool = True
    root_translation: bool = False
    max_joint_step: float = 1.0
    limit_bias: float = 0.5
    restarts: int = 3
    stall_tolerance: float = 1e-3
    stall_iterations: int = 3
    seed: int = 0
    orientation_weight: float = 0.1
    spine_stiffness: float = 100.0

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise SettingsError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
        _check(0.0 < self.step <= 1.0, f"step must be in (0, 1], got {self.step}")
        _check(
            self.epsilon > 0.0 and math.isfinite(self.epsilon),
            f"epsilon must be > 0 (file units), got {self.epsilon}",
        )
        _check(
            _is_int(self.max_iterations) and self.max_iterations >= 1,
            f"max_iterations must be an integer >= 1, got {self.max_iterations}",
        )
        _check(
            self.damping >= 0.0 and math.isfinite(self.damping),
            f"damping must be >= 0, got {self.damping}",
        )
        _check(
            self.max_joint_step > 0.0,
            f"max_joint_step must be > 0 (radians), got {self.max_joint_step}",
        )
        _check(
            0.0 <= self.limit_bias <= 1.0,
            f"limit_bias must be in [0, 1], got {self.limit_bias}",
        )
        _check(
            _is_int(self.restarts) and self.restarts >= 0,
            f"restarts must be an integer >= 0, got {self.restarts}",
        )
        _check(
            self.stall_tolerance >= 0.0,
            f"stall_tolerance must be >= 0, got {self.stall_tolerance}",
        )
        _check(
            _is_int(self.stall_iterations) and self.stall_iterations >= 1,
            f"stall_iterations must be an integer >= 1, got {self.stall_iterations}",
        )
        _check(
            self.orientation_weight > 0.0 and math.isfinite(self.orientation_weight),
            f"orientation_weight must be > 0 (metres per radian), got {self.orientation_weight}",
        )
        _check(
            self.spine_stiffness >= 1.0 and math.isfinite(self.spine_stiffness),
            f"spine_stiffness must be >= 1, got {self.spine_stiffness}",
        )


@dataclass(frozen=True)
class IKResult:
    """The outcome of one :func:`~ik_viewer.solve_ik` call.

    Attributes:
        converged: Every effector is within ``epsilon`` of its target (the
            original framework's "stable").
        iterations: Update steps taken, restarts included (0 when the start
            pose had already converged).
        error: Final largest effector error, file units: a position target's
            distance, or ``w_o·angle`` for an orientation target (see
            ``IKSettings.orientation_weight``).
        pose: The solved pose (a new object; the input pose is untouched).
        history: After each iteration, in order, the lowest error (largest
            effector distance, file units) reached so far in this solve;
            ``len(history) == iterations`` and ``history[-1] == error`` (empty
            when no step was taken). Without restarts every step lowers the
            error, so this is simply the error after each iteration. After a
            re-seed, a flat stretch marks iterations of an attempt that had not
            yet beaten the best one (discarded attempts are not shown as rises).
        reason: ``"converged"``, ``"max_iterations"``, ``"stalled"`` (no more
            progress: out of reach, or stuck and out of restarts) or
            ``"singular"`` (``pinv`` only: ``JJᵀ`` is singular).
        initial_error: Largest effector distance at the start pose, file units.
        positions: Final end point of each effector, ``{bone: (x, y, z)}``
            (orientation-only effectors included).
        restarts: Re-seeds used.
        orientation_errors: Per orientation target, the angle left between the
            bone's frame and its target, radians, ``{bone: angle}``.
        pole_errors: Per pole target, the elbow's swivel angle from the pole's
            plane, radians, ``{bone: |φ|}`` (NaN where undefined: a straight
            limb, or a pole on the limb's axis).
    """

    converged: bool
    iterations: int
    error: float
    pose: Pose
    history: tuple[float, ...]
    reason: str
    initial_error: float
    positions: Mapping[str, tuple[float, float, float]] = field(default_factory=dict)
    restarts: int = 0
    orientation_errors: Mapping[str, float] = field(default_factory=dict)
    pole_errors: Mapping[str, float] = field(default_factory=dict)
