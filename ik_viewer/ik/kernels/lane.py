"""Many poses of one chain at once: the generated kernel over numpy lane arrays."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ik_viewer.errors import IKViewerError
from ik_viewer.ik.layout import ChainLayout


class LaneEvaluator:
    """FK and the exact Jacobian of ``L`` poses of one chain at once.

    It runs the chain's generated kernel (:meth:`~ik_viewer.ik.chain.Chain.python_kernel`) once,
    with every name a ``(L,)`` numpy array instead of a float (numpy's ``cos``
    and ``sin``): one formula for both, vectorised over the lane axis, so the
    cost of a call is that of the kernel's few hundred lines, whatever ``L``.

    Args:
        chain: The chain.
        values: ``(L, n_dofs)`` pose values, radians (each lane's base frame,
            ``l`` and bone translation values come from them).
        kernel: The kernel compiled over numpy.
    """

    def __init__(self, chain: ChainLayout, values: NDArray[np.float64], kernel: Callable[..., Any]) -> None:
        if values.ndim != 2 or values.shape[1] != chain.skeleton.n_dofs:
            raise IKViewerError(f"values must have shape (L, {chain.skeleton.n_dofs}), got {values.shape}")
        self.chain, self.kernel = chain, kernel
        self.L = int(values.shape[0])
        self.values_T = np.ascontiguousarray(values.T)  # (n_dofs, L): row j is DOF j of every lane
        self.base = chain.lane_base_frames(self.values_T)
        self.k, self.n = len(chain.effectors), chain.n_columns
        self.jac_index = None if chain.serial else chain.jacobian_index()
        # Set by the first call: the kernel's entries that vary by lane, their flat
        # positions, and the Jacobian of the constant entries.
        self._varying: list[int] | None = None
        self._varying_pos = np.zeros(0, dtype=np.int64)
        self._template = np.zeros(0)

    def base_frames(self) -> NDArray[np.float64]:
        """``(L, 12)``: each lane's :meth:`~ik_viewer.ik.chain.Chain.base_frame` (``F`` row-major, then the point)."""
        return np.stack([np.broadcast_to(np.asarray(x, dtype=np.float64), (self.L,)) for x in self.base], axis=1)

    def __call__(
        self, Q: NDArray[np.float64], rows: NDArray[np.int64] | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Effector end points ``(m, 3k)`` and Jacobian ``(m, 3k, n)`` at chain variables ``Q``
        ``(m, n_vars)`` of the lanes ``rows`` (``(m,)`` indices; None: all ``L`` lanes)."""
        k, n = self.k, self.n
        base, values_T = self.base, self.values_T
        if rows is not None:
            base = tuple(x if np.ndim(x) == 0 else x[rows] for x in base)
            values_T = values_T[:, rows]
        L = Q.shape[0]
        p, jac = self.kernel(np.ascontiguousarray(Q.T), base, values_T, True)
        P_T = np.empty((3 * k, L))
        for i, x in enumerate(p):
            P_T[i] = x
        if self.jac_index is None:  # serial: three full rows
            J_T = np.empty((3 * n, L))
            for r, row in enumerate(jac):
                for c, x in enumerate(row):
                    J_T[r * n + c] = x
            return P_T.T.copy(), J_T.T.copy().reshape(L, 3 * k, n)
        # The entries that can be non-zero: the ones that vary by lane gathered lane-last,
        # then written at their flat positions into a copy of the constant ones (the
        # root translation's 1s), so that no dense lane-last Jacobian is transposed.
        if self._varying is None:
            self._varying = [i for i, x in enumerate(jac) if np.ndim(x) > 0]
            template = np.zeros(3 * k * n)
            for pos, x in zip(self.jac_index.tolist(), jac):
                if np.ndim(x) == 0:
                    template[pos] = x
            self._template, self._varying_pos = template, self.jac_index[self._varying]
        S_T = np.empty((len(self._varying), L))
        for r, i in enumerate(self._varying):
            S_T[r] = jac[i]
        J = np.empty((L, 3 * k * n))
        J[:] = self._template
        J[:, self._varying_pos] = S_T.T
        return P_T.T.copy(), J.reshape(L, 3 * k, n)
