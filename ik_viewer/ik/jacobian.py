"""The public Jacobian: FK outputs and the exact Jacobian of a chain, in the chain's or the pose's layout."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ik_viewer.errors import IKViewerError
from ik_viewer.model.skeleton import Pose, Skeleton

from .chain import Chain, build_chain
from .layout import PLAIN, KernelOutputs


def pose_values(skel: Skeleton, pose: Pose | ArrayLike) -> NDArray[np.float64]:
    """A pose as a fresh float64 vector, checked to be ``(n_dofs,)``."""
    values = np.array(pose.values if isinstance(pose, Pose) else pose, dtype=np.float64)
    if values.shape != (skel.n_dofs,):
        raise IKViewerError(f"pose must have shape ({skel.n_dofs},), got {values.shape}")
    return values


def chain_jacobian(
    chain: Chain, values: NDArray[np.float64], backend: str | None = None, outputs: KernelOutputs = PLAIN
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Kernel outputs and Jacobian ``(n_rows, n)`` of the chain's columns.

    Args:
        chain: From :func:`build_chain`.
        values: Pose values ``(n_dofs,)``, radians.
        backend: ``"python"``, ``"numpy"`` (serial chains, plain outputs only) or None (automatic).
        outputs: Extra points and frames (see :class:`KernelOutputs`).

    Returns:
        ``(values, J)``: the effector end points and extra points ``(k + n_points, 3)``
        followed by the frames (three rows of 3 each, row-major), and the Jacobian.
    """
    use_np = (chain.use_numpy() if backend is None else backend == "numpy") and outputs.plain
    lst = values.tolist()
    q = values[chain.var_dofs]
    if use_np:
        plan = chain.serial_plan()
        p, J = plan.evaluate(q, plan.constants(lst))
        assert J is not None
        return p.reshape(1, 3), J
    kern = chain.python_kernel(outputs)
    p_t, jac = kern(q.tolist(), chain.base_frame(lst), lst, True)
    J = chain.dense_jacobian(jac, outputs)
    assert J is not None
    return np.array(p_t).reshape(-1, 3), J


def ik_jacobian(
    skel: Skeleton,
    pose: Pose | ArrayLike,
    effectors: Iterable[str],
    start: str | None = None,
    locked: Mapping[str, Iterable[str]] | None = None,
    root_translation: bool = False,
    backend: str | None = None,
    orientation: bool = False,
) -> NDArray[np.float64]:
    """The IK Jacobian in the full pose layout.

    Args:
        skel: The skeleton.
        pose: A pose (radians).
        effectors: As for :func:`build_chain`.
        start: As for :func:`build_chain`.
        locked: As for :func:`build_chain`.
        root_translation: As for :func:`build_chain`.
        backend: ``"python"``, ``"numpy"`` or None (automatic), see :func:`chain_jacobian`.
        orientation: Add the angular rows: ∂(world rotation vector of each
            effector's frame ``G_b·C_b``)/∂(pose value), radians per radian.

    Returns:
        ``(3k, n_dofs)`` (``(6k, n_dofs)`` with ``orientation``, the angular rows
        after the position rows): ∂(end point of each effector)/∂(pose value),
        file units per radian, effectors in the given order; zero columns for
        DOFs outside the chain and for locked DOFs.
    """
    chain = build_chain(skel, effectors, start, locked, root_translation)
    outputs = KernelOutputs(frames=tuple(range(len(chain.effectors)))) if orientation else PLAIN
    _, Jc = chain_jacobian(chain, pose_values(skel, pose), backend, outputs)
    J = np.zeros((Jc.shape[0], skel.n_dofs))
    J[:, chain.dofs] = Jc
    return J
