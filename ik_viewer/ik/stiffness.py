"""Per-DOF stiffness: which bones are stiff by default, and the solver's column weights.

A DOF of stiffness ``k`` (>= 1 by default, any value > 0 allowed) enters the
solve as a weighted least-squares column: the update minimises
``Σ k_j Δθ_j²`` among the updates that reach the target (damped, for ``dls``),
so it gets ``1/k`` of the motion a unit-stiffness DOF of the same effect gets.
That is one solve, the backends' columns scaled by ``1/√k`` and the step by
``1/√k`` again (:func:`~ik_viewer.ik.backends.weighted_step`); there is no
second attempt. Stiff DOFs still move when nothing else can reach.

A solve's stiffness is set once, from its start error (:func:`faded`): a move
up to :data:`STIFF_REACH` of the chain's reach (a drag step, a raised hand)
gets the full ``k``; a longer one ``1 + (k − 1)(ℓ/e₀)²`` (``ℓ`` that length,
``e₀`` the start error), so a long reach bends the torso as a body does. A
stiff spine kept at full ``k`` on a long reach made the arm contort through
many nonlinear iterations (a reach from the rest pose: 1.3x the iterations at
``k`` = 100).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ik_viewer.model.humanoid import find_humanoid
from ik_viewer.model.skeleton import Skeleton

from .chain import Chain
from .settings import positive_value

#: The spine and neck bones of the CMU (and VICON) skeletons, by name.
CMU_SPINE = ("lowerback", "upperback", "thorax", "lowerneck", "upperneck")


def spine_bones(skel: Skeleton) -> tuple[str, ...]:
    """The skeleton's spine bones, stiff by default.

    By name when the skeleton has the CMU spine (``lowerback``, ``upperback``,
    ``thorax``, ``lowerneck``, ``upperneck``); otherwise the spine and the neck that
    :func:`~ik_viewer.model.humanoid.find_humanoid` finds (MotionBuilder, Mixamo with or
    without a ``prefix:``, Biovision names, else the tree's shape): the bones from the hips
    up to where the arms and the neck branch off, and the neck. Never the head, the arms or
    the hands (a Mixamo rig's finger leaves made a count of leaves take those), never a BVH
    helper bone, only bones with DOFs.
    """
    named = tuple(skel.bones[i].name for i in (skel.find(n) for n in CMU_SPINE) if i is not None)
    if skel.find("lowerback") is not None and skel.find("thorax") is not None:
        return named
    h = find_humanoid(skel)
    neck = h.bone("neck")
    found = [*h.spine, *([] if neck is None else [neck])]
    return tuple(skel.bones[i].name for i in found if skel.bones[i].dofs and not skel.bones[i].helper)


def default_stiffness(skel: Skeleton, spine: float) -> dict[str, float]:
    """``{bone: stiffness}`` the solver uses when none is given: ``spine`` for each of
    :func:`spine_bones` (``IKSettings.spine_stiffness``), 1 for every other bone (not listed)."""
    return {} if spine == 1.0 else dict.fromkeys(spine_bones(skel), float(spine))


#: A move whose start error is at most this fraction of the chain's reach gets the full stiffness.
STIFF_REACH = 0.3


def fade(err0: float, reach: float) -> float:
    """The factor on ``k − 1`` of a problem that starts ``err0`` from its targets: 1 up to
    :data:`STIFF_REACH` of ``reach``, ``(ℓ/err0)²`` beyond."""
    near = STIFF_REACH * reach
    if not err0 > near:
        return 1.0
    r = near / err0
    return r * r


def faded_scales(winv: NDArray[np.float64], err0: float, reach: float) -> list[float]:
    """``1/√k`` per column of one problem with ``k`` :func:`faded` (plain floats: a drag solves one a frame).

    A move within :data:`STIFF_REACH` (a drag step, a met target) gets the full ``k``: those scales
    are computed once per ``winv`` (a read-only array, cached by identity) and shared, read only."""
    f = fade(err0, reach)
    if f == 1.0:
        found = _FULL_SCALES.get(id(winv))
        if found is not None and found[0] is winv:
            return found[1]
    out = [math.sqrt(1.0 / (1.0 + (1.0 / w - 1.0) * f)) for w in winv.tolist()]
    if f == 1.0 and not winv.flags.writeable:
        if len(_FULL_SCALES) >= 64:
            _FULL_SCALES.clear()
        _FULL_SCALES[id(winv)] = (winv, out)
    return out


#: ``faded_scales`` at the full stiffness, by the identity of the read-only ``1/k`` array (kept with it).
_FULL_SCALES: dict[int, tuple[NDArray[np.float64], list[float]]] = {}


def faded(winv: NDArray[np.float64] | None, err0: Any, reach: float) -> NDArray[np.float64] | None:
    """The ``1/k`` of a solve that starts ``err0`` from its targets (file units; ``(L,)`` for
    lanes, then ``(L, n)`` out): ``k`` itself up to :data:`STIFF_REACH` of ``reach``, beyond it
    ``1 + (k − 1)(ℓ/err0)²`` (:func:`fade`). None stays None (no stiff column)."""
    if winv is None:
        return None
    if np.ndim(err0) == 0:
        return 1.0 / (1.0 + (1.0 / winv - 1.0) * fade(float(err0), reach))
    f = np.array([fade(e, reach) for e in np.asarray(err0, dtype=np.float64).tolist()])
    return 1.0 / (1.0 + (1.0 / winv - 1.0) * f[:, None])


def _checked(skel: Skeleton, stiffness: Mapping[str, float]) -> dict[int, float]:
    return {skel.index(name): positive_value("stiffness", name, v) for name, v in stiffness.items()}


def inverse_stiffness(chain: Chain, spine: float, stiffness: Mapping[str, float] | None) -> NDArray[np.float64] | None:
    """``1/k`` per column of the chain ``(n,)``, or None when every column has ``k = 1``.

    Args:
        chain: The chain.
        spine: The default stiffness of the spine bones.
        stiffness: ``{bone: k}`` that replace the defaults for those bones (names
            checked, any bone of the skeleton).

    Raises:
        BoneNameError: An unknown bone.
        SettingsError: A value that is not a finite number > 0.
    """
    if not stiffness:  # the defaults: the same for every solve on this chain
        return chain.memo(
            ("inverse_stiffness", spine),
            lambda: _columns(chain, _checked(chain.skeleton, default_stiffness(chain.skeleton, spine))),
        )
    defaults = chain.memo(  # the spine found once per chain, not at every solve of a drag
        ("default_stiffness", spine), lambda: _checked(chain.skeleton, default_stiffness(chain.skeleton, spine))
    )
    per_bone = {**defaults, **_checked(chain.skeleton, stiffness)}
    return _columns(chain, per_bone)


def _columns(chain: Chain, per_bone: Mapping[int, float]) -> NDArray[np.float64] | None:
    """``1/k`` per column from ``{bone index: k}`` (None: all 1)."""
    skel = chain.skeleton
    owner = {b.dof_start + k: b.index for b in skel.bones for k in range(len(b.dofs))}
    k = np.array([per_bone.get(owner[int(j)], 1.0) for j in chain.dofs])
    if bool(np.all(k == 1.0)):
        return None
    out = 1.0 / k
    out.flags.writeable = False
    return out
