"""The numpy evaluator of a long serial chain: 4x4 nodes composed by a parallel prefix scan."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ik_viewer.errors import IKViewerError
from ik_viewer.ik.layout import ChainLayout

_SCAN_DIRECT = 48


def _prefix_products(H: NDArray[np.float64]) -> NDArray[np.float64]:
    """Inclusive prefix products ``H[0] @ ... @ H[i]`` of ``(n, 4, 4)`` matrices.

    Up to ``_SCAN_DIRECT`` nodes, Hillis and Steele's doubling (``log2 n``
    vectorised products over the whole array: few numpy calls). Above it,
    Blelloch's work-efficient step: multiply neighbours pairwise, scan the
    half-length sequence, then fill in the even positions, so the total work
    stays about ``2n`` products.
    """
    n = H.shape[0]
    if n <= _SCAN_DIRECT:
        W = H.copy()
        s = 1
        while s < n:
            W[s:] = W[:-s] @ W[s:]
            s *= 2
        return W
    m = n // 2
    pairs = H[0 : 2 * m : 2] @ H[1 : 2 * m : 2]
    if n % 2:
        pairs = np.concatenate([pairs, H[-1:]])
    P = _prefix_products(pairs)
    out = np.empty_like(H)
    out[1::2] = P[:m]
    out[0] = H[0]
    out[2::2] = P[: (n - 1) // 2] @ H[2::2]
    return out


def _skew(a: int) -> NDArray[np.float64]:
    S = np.zeros((3, 3))
    j, k = (a + 1) % 3, (a + 2) % 3
    S[k, j], S[j, k] = 1.0, -1.0
    return S


class SerialPlan:
    """Numpy evaluator of a single-effector chain: one homogeneous 4x4 node per bone.

    Every bone gets three token slots (missing ones are the identity), each
    ``R = I + sin θ·S + (1 − cos θ)·S²`` (Rodrigues; ``S`` the axis' skew
    matrix), so ``M_b = R_2 R_1 R_0`` for all bones at once. Node ``b`` is
    ``[[K_b M_b, u_b], [0, 1]]`` with the bone's start offset
    ``u_b = v_parent + K_b t_b``; the prefix products ``W_b`` hold ``F_b`` and
    the start point of bone ``b``. The token axes are those of the pre-rotation
    frame ``P = F_parent K_b``: ``P e`` for the last token, ``P R_2 e`` and
    ``P R_2 R_1 e`` for the earlier ones; a rotation keeps its own axis, so the
    first token's is a column of ``F_b = P R_2 R_1 R_0`` (the scan's), the last
    token's a column of ``P``, the middle one's ``P`` times a column of ``R_2``.
    """

    def __init__(self, chain: ChainLayout) -> None:
        if not chain.serial:
            raise IKViewerError("the numpy evaluator takes single-effector chains only")
        self.chain = chain
        B = len(chain.slots)
        n_cols = chain.n_columns
        self.S1 = np.zeros((B, 3, 3, 3))  # (bone, token slot, 3, 3)
        self.S2 = np.zeros((B, 3, 3, 3))
        self.var = np.zeros((B, 3), dtype=np.int64)
        self.K = np.array([sl.K for sl in chain.slots], dtype=np.float64).reshape(B, 3, 3)
        col_bone, col_slot, col_axis, col_index = [], [], [], []
        for b, slot in enumerate(chain.slots):
            if len(slot.rot_axes) > 3:
                raise IKViewerError(f"bone {chain.skeleton.bones[slot.bone].name!r} has more than 3 rotation DOFs")
            for k, (var, a) in enumerate(zip(slot.rot_vars, slot.rot_axes, strict=True)):
                S = _skew(a)
                self.S1[b, k], self.S2[b, k] = S, S @ S
                self.var[b, k] = var
                if var < n_cols:
                    col_bone.append(b)
                    col_slot.append(k)
                    col_axis.append(a)
                    col_index.append(var)
        self.col_bone = np.array(col_bone, dtype=np.int64)
        self.col_slot = np.array(col_slot, dtype=np.int64)
        self.col_axis = np.array(col_axis, dtype=np.int64)
        self.col_index = np.array(col_index, dtype=np.int64)
        # Per token slot: (bones, axes, positions among the rotation columns) of its columns.
        self.by_slot = tuple(
            (self.col_bone[at], self.col_axis[at], at) for at in (np.flatnonzero(self.col_slot == k) for k in range(3))
        )
        self.trans_cols = np.flatnonzero(chain.col_translation)
        root = chain.slots[0] if chain.slots[0].is_root else None
        self.root_t_vars = np.array([v for v in root.t_vars if v >= 0] if root else [], dtype=np.int64)
        self.root_t_axes = np.array([a for a, v in enumerate(root.t_vars) if v >= 0] if root else [], dtype=np.int64)
        self.trans_axes = np.array([root.t_vars.index(int(c)) for c in self.trans_cols] if root else [], dtype=np.int64)
        self.eye = np.broadcast_to(np.eye(3), (B, 3, 3, 3))
        # What constants() reads of the pose values: an index of -1 reads the 0.0 appended to them.
        self.t_index = np.array([sl.t_dofs for sl in chain.slots], dtype=np.int64).reshape(B, 3)
        self.l_index = np.array([sl.l_dof for sl in chain.slots], dtype=np.int64)
        self.lengths = np.array([sl.length for sl in chain.slots], dtype=np.float64)
        self.v_axes = np.array([sl.v_axis for sl in chain.slots], dtype=np.float64).reshape(B, 3)
        self.placed = np.array([not sl.is_root for sl in chain.slots])  # the root's start offset is in the base

    def constants(
        self, values: Sequence[float], base_frame: Sequence[float] | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Per-solve ``(H, base, v_eff)``: nodes with their start offsets, the base
        transform (the start bone's parent; ``base_frame``: :meth:`~ik_viewer.ik.chain.Chain.base_frame`
        of ``values`` when the caller has it), the effector's end offset. Every bone at once:
        ``u_b = v_parent + K_b t_b``, ``v_b = v_axis,b·(length_b + l_b)``."""
        B = len(self.chain.slots)
        vals = np.append(np.asarray(values, dtype=np.float64), 0.0)
        t = vals[self.t_index]
        v = self.v_axes * (self.lengths + vals[self.l_index])[:, None]
        K = self.K
        u = K[:, :, 0] * t[:, 0, None] + K[:, :, 1] * t[:, 1, None] + K[:, :, 2] * t[:, 2, None]
        u[1:] += v[:-1]
        H = np.zeros((B, 4, 4))
        H[:, 3, 3] = 1.0
        H[:, :3, 3] = u * self.placed[:, None]
        f = self.chain.base_frame(values) if base_frame is None else base_frame
        base = np.eye(4)
        base[:3, :3] = np.array(f[:9]).reshape(3, 3)
        base[:3, 3] = f[9:]
        return H, base, np.array([*v[-1], 1.0])

    def evaluate(
        self,
        q: NDArray[np.float64],
        consts: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]],
        jac: bool = True,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
        """End point ``(3,)`` and Jacobian ``(3, n)`` (or None) at chain variables ``q``."""
        H0, base, v_eff = consts
        ang = q[self.var]  # (B, 3); unused slots have S = 0, so their angle does not matter
        R = self.eye + np.sin(ang)[..., None, None] * self.S1 + (1.0 - np.cos(ang))[..., None, None] * self.S2
        R0, R1, R2 = R[:, 0], R[:, 1], R[:, 2]
        R21 = R2 @ R1
        H = H0.copy()
        H[:, :3, :3] = self.K @ (R21 @ R0)
        if self.root_t_vars.size:
            H[0, self.root_t_axes, 3] = q[self.root_t_vars]
        H[0] = base @ H[0]
        W = _prefix_products(H)
        p = (W[-1] @ v_eff)[:3]
        if not jac:
            return p, None
        F_parent = np.concatenate([base[None, :3, :3], W[:-1, :3, :3]])
        P = F_parent @ self.K  # (B, 3, 3): each bone's pre-rotation frame
        # A token's rotation keeps its own axis, so its world axis is a column: of the bone's
        # frame P R2 R1 R0 (slot 0), of P R2 (slot 1: P times R2's column), of P (slot 2).
        a = np.empty((self.col_bone.size, 3))
        (b0, x0, i0), (b1, x1, i1), (b2, x2, i2) = self.by_slot
        a[i0] = W[b0, :3, x0]
        a[i1] = (P[b1] * R2[b1, :, x1][:, None, :]).sum(axis=2)
        a[i2] = P[b2, :, x2]
        d = p - W[self.col_bone, :3, 3]
        J = np.zeros((3, self.chain.n_columns))
        J[0, self.col_index] = a[:, 1] * d[:, 2] - a[:, 2] * d[:, 1]
        J[1, self.col_index] = a[:, 2] * d[:, 0] - a[:, 0] * d[:, 2]
        J[2, self.col_index] = a[:, 0] * d[:, 1] - a[:, 1] * d[:, 0]
        if self.trans_cols.size:
            J[self.trans_axes, self.trans_cols] = 1.0
        return p, J
