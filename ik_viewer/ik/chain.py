"""IK chains: which DOFs move, and fast evaluators of FK and the exact Jacobian.

A chain runs from one or more effector bones (their end points) up to a start
bone, inclusive. Its *variables* are the rotation tokens of the bones on those
paths (plus the root translation when the chain reaches the root); its
*columns* are the variables that may move: not locked, and translation only
when root translation is on.

FK is written per bone in the form the evaluators use (column vectors):

    T_b = F_parent · K_b · R_k ⋯ R_1,    K_b = C_parentᵀ C_b (the root: C_root),
    start_b = end_parent + F_parent K_b t_b,  end_b = start_b + T_b (C_bᵀ d_b)(length_b + l),

where ``F`` is ``T`` after all of a bone's rotations (``G_b = F_b C_bᵀ``) and the
rotations ``R_i`` follow the bone's tokens in file order. It is the Acclaim
FK of ``fk.py`` regrouped. The exact world axis of token ``i`` is column
``axis_i`` of ``F_parent K_b R_k ⋯ R_i`` (a rotation leaves its own axis fixed),
which is ``R_pre R_k ⋯ R_(i+1) e_i`` of ACCLAIM.md; its Jacobian column is
``a_i × (p − start_b)``.

Two evaluators share that data (:mod:`ik_viewer.ik.kernels`), built on first use
and kept on the chain (:meth:`Chain.memo`):
    * :meth:`Chain.python_kernel` (:mod:`~ik_viewer.ik.kernels.codegen`) generates straight-line Python over floats for
      the chain (constants folded, zero terms dropped). Small numpy calls cost
      about a microsecond each, so for the tens of DOFs of a real body this is
      several times faster than numpy. The same generated text, compiled
      with numpy's ``cos`` and ``sin``, evaluates many *lanes* at once (every
      name a ``(L,)`` array instead of a float): :meth:`Chain.lane_evaluator`
      (:mod:`~ik_viewer.ik.kernels.lane`), the evaluator of batched solves over the frames of a clip.
    * :meth:`Chain.serial_plan` (:mod:`~ik_viewer.ik.kernels.serial`) evaluates a single-effector chain with numpy: one
      4x4 homogeneous transform per bone, composed by a work-efficient
      parallel prefix scan (``2 log2 n`` vectorised products), so the cost per
      iteration grows about linearly with the chain length.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Callable, Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar, cast

import numpy as np
from numpy.typing import NDArray

from ik_viewer.errors import ChainError
from ik_viewer.model.skeleton import ROTATION_DOFS, TRANSLATION_DOFS, Skeleton

from .kernels.codegen import (
    LANE_MATH,
    Kernel,
    KernelFn,
    NormalKernelFn,
    generate_kernel,
    generate_normal_kernel,
    generate_points,
    generate_prefix,
)
from .kernels.lane import LaneEvaluator
from .kernels.serial import SerialPlan
from .layout import PLAIN, KernelOutputs, Slot, snap

#: Chains with more columns than this use the numpy evaluator when they are serial.
NUMPY_MIN_COLUMNS = 80

T = TypeVar("T")

# --------------------------------------------------------------------------- data


@dataclass(frozen=True, eq=False)
class Chain:
    """The DOFs an IK solve moves, resolved once and cached per skeleton.

    Chain *variables* are the values the evaluators read: the columns first
    (variable ``j < n`` is column ``j``), then the chain's locked or fixed
    values.

    A chain refers to its skeleton weakly (the chain cache of :func:`build_chain` must not keep
    skeletons alive): it is valid while its skeleton is alive.

    Attributes:
        skeleton: The skeleton (a property over a weak reference; :class:`ChainError` once the
            skeleton is gone).
        effectors: Effector bone indices, ``(k,)``.
        start: Index of the start bone (the last movable bone).
        bones: Indices of the chain's bones, parents before children.
        dofs: Pose-layout index of each Jacobian column (the free DOFs), ``(n,)``.
        affects: ``(k, n)``: True where column ``j`` can move effector ``r``.
        var_dofs: Pose-layout index of each chain variable, ``(n_vars,)``.
        col_translation: ``(n,)``: True for root translation columns.
        reach: Per effector, the summed rest length of its bones in the chain.
        lower, upper: ASF limits of each column, radians (file units for
            translation), ``±inf`` where unlimited.
    """

    skeleton_ref: Callable[[], Skeleton | None] = field(repr=False)
    effectors: tuple[int, ...]
    start: int
    bones: tuple[int, ...]
    dofs: NDArray[np.int64]
    affects: NDArray[np.bool_]
    var_dofs: NDArray[np.int64]
    col_translation: NDArray[np.bool_]
    reach: tuple[float, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    slots: tuple[Slot, ...] = field(repr=False)
    prefix: tuple[Slot, ...] = field(repr=False)
    eff_slots: tuple[int, ...] = field(repr=False)
    _memo: dict[Hashable, object] = field(default_factory=dict, repr=False)

    @property
    def skeleton(self) -> Skeleton:
        """The skeleton the chain was built on."""
        skel = self.skeleton_ref()
        if skel is None:
            raise ChainError("the chain's skeleton no longer exists (a chain does not keep its skeleton alive)")
        return skel

    def memo(self, key: Hashable, build: Callable[[], T]) -> T:
        """The value cached on this chain under ``key``, built by ``build()`` on first use.

        The chain's own evaluators are cached here; other modules cache what depends
        only on the chain (its default stiffness columns, its scale) under keys of
        their own (a tuple starting with a string naming the value).
        """
        try:
            return cast(T, self._memo[key])
        except KeyError:
            value = self._memo[key] = build()
            return value

    def var_list(self) -> list[int]:
        """:attr:`var_dofs` as a list of ints (indexing a list of pose values with it: every solve)."""
        found = self._memo.get("var_list")
        if found is None:
            found = self.memo("var_list", lambda: [int(j) for j in self.var_dofs])
        return found  # type: ignore[return-value]

    @property
    def n_columns(self) -> int:
        """Number of Jacobian columns (free DOFs)."""
        return int(self.dofs.shape[0])

    @property
    def serial(self) -> bool:
        """True for a single effector (one path, no branches)."""
        return len(self.effectors) == 1

    def use_numpy(self) -> bool:
        """The evaluator choice: numpy for long serial chains, Python floats otherwise."""
        return self.serial and self.n_columns > NUMPY_MIN_COLUMNS

    def python_kernel(self, outputs: KernelOutputs = PLAIN) -> KernelFn:
        """The generated evaluator ``kernel(q, base, v, jac)`` (compiled on first use).

        See :func:`~ik_viewer.ik.kernels.codegen.generate_kernel`; its source: :meth:`generated`.
        """
        return self._kernel(outputs)[0].fn

    def generated(self, outputs: KernelOutputs = PLAIN) -> Kernel:
        """The generated evaluator of :meth:`python_kernel` with its source (a frozen
        :class:`~ik_viewer.ik.kernels.codegen.Kernel`)."""
        return self._kernel(outputs)[0]

    def _kernel(self, outputs: KernelOutputs) -> tuple[Kernel, NDArray[np.int64] | None]:
        key = "python" if outputs.plain else ("python", outputs)
        found = self._memo.get(key)  # the hot path: an evaluation per iteration asks
        return self.memo(key, lambda: generate_kernel(self, outputs)) if found is None else found  # type: ignore[return-value]

    def points_kernel(self, outputs: KernelOutputs) -> Callable[..., tuple[float, ...]]:
        """FK alone, ``points(q, base, v) -> p`` (compiled on first use; see
        :func:`~ik_viewer.ik.kernels.codegen.generate_points`)."""
        return self.memo(("points", outputs), lambda: generate_points(self, outputs)).fn

    def normal_kernel(self, scaled: bool) -> NormalKernelFn:
        """A serial chain's FK with the normal equations of a step, column scales read when ``scaled``
        (compiled on first use; see :func:`~ik_viewer.ik.kernels.codegen.generate_normal_kernel`)."""
        key = ("normal", scaled)
        found = self._memo.get(key)  # read every solve
        if found is None:
            found = self.memo(key, lambda: generate_normal_kernel(self, self.mid_range(), scaled).fn)
        return found  # type: ignore[return-value]

    def n_rows(self, outputs: KernelOutputs = PLAIN) -> int:
        """Rows of the kernel's Jacobian: 3 per effector, point and frame."""
        return 3 * (len(self.effectors) + len(outputs.points) + len(outputs.frames))

    def mid_range(self) -> tuple[float, ...]:
        """Per column, the middle of its limits (NaN where a limit is infinite)."""
        found = self._memo.get("mid_range")  # read every solve
        if found is None:
            found = self.memo(
                "mid_range",
                lambda: tuple(
                    0.5 * (a + b) if math.isfinite(a) and math.isfinite(b) else math.nan
                    for a, b in zip(self.lower, self.upper, strict=True)
                ),
            )
        return found  # type: ignore[return-value]

    @property
    def any_mid_range(self) -> bool:
        """True when some column has a finite range (so a pull to mid-range can act)."""
        found = self._memo.get("any_mid_range")  # read every solve
        if found is None:
            found = self.memo("any_mid_range", lambda: any(x == x for x in self.mid_range()))
        return found  # type: ignore[return-value]

    def base_frame(self, values: Sequence[float]) -> tuple[float, ...]:
        """``F`` and end point of the start bone's parent, from pose values (a list).

        Returns 12 floats: ``F`` row-major, then x y z. For a chain that starts at
        the root, the identity and ``:root position``.
        """
        return self._prefix()(values)

    def _prefix(self) -> Callable[[Any], tuple[Any, ...]]:
        found = self._memo.get("prefix")  # read every solve
        kernel = self.memo("prefix", lambda: generate_prefix(self)) if found is None else cast(Kernel, found)
        return kernel.fn

    def jacobian_index(self, outputs: KernelOutputs = PLAIN) -> NDArray[np.int64]:
        """Several effectors: flat ``(n_rows, n)`` positions of the kernel's Jacobian values."""
        index = self._kernel(outputs)[1]
        if index is None:
            raise ChainError("a serial chain's kernel gives full Jacobian rows, not an index")
        return index

    def dense_jacobian(
        self, values: Sequence[Any] | None, outputs: KernelOutputs = PLAIN
    ) -> NDArray[np.float64] | None:
        """The kernel's Jacobian output as a ``(n_rows, n)`` array (None stays None)."""
        if values is None:
            return None
        if self.serial:
            return np.array(values, dtype=np.float64).reshape(self.n_rows(outputs), self.n_columns)
        J = np.zeros((self.n_rows(outputs), self.n_columns))
        J.reshape(-1)[self.jacobian_index(outputs)] = values
        return J

    def lane_evaluator(self, values: NDArray[np.float64]) -> LaneEvaluator:
        """FK and the exact Jacobian of many poses at once (see :class:`LaneEvaluator`).

        Args:
            values: ``(L, n_dofs)`` pose values, radians: one lane per row (the
                values outside the chain fix each lane's base frame, ``l`` and
                bone translations).
        """
        kern = self.memo("lanes", lambda: self.generated().over(LANE_MATH).fn)
        return LaneEvaluator(self, values, kern)

    def lane_base_frames(self, values_T: NDArray[np.float64]) -> tuple[Any, ...]:
        """:meth:`base_frame` of every lane: 12 entries, each a ``(L,)`` array or a
        float shared by every lane, from ``values_T`` ``(n_dofs, L)``."""

        def build() -> Callable[[Any], tuple[Any, ...]]:
            if not self.prefix:
                return self._prefix()
            return self.memo("prefix", lambda: generate_prefix(self)).over(LANE_MATH).fn

        k = self.memo("lane_prefix", build)
        return k(values_T)

    def serial_plan(self) -> SerialPlan:
        """The numpy evaluator for a serial chain (built on first use)."""
        return self.memo("numpy", lambda: SerialPlan(self))


def chain_start_bones(skel: Skeleton, effector: str | Sequence[str]) -> tuple[str, ...]:
    """Valid start bones for an effector, or for several effectors solved together.

    Args:
        skel: The skeleton.
        effector: A bone name, or several.

    Returns:
        Bone names from the effector itself up to the root (for several
        effectors, their common ancestors, nearest first).

    Raises:
        BoneNameError: An unknown bone name (the message lists the valid ones).
    """
    names = [effector] if isinstance(effector, str) else list(effector)
    if not names:
        raise ChainError("at least one effector is needed")
    common = list(skel.ancestors(skel.index(names[0])))
    for n in names[1:]:
        anc = set(skel.ancestors(skel.index(n)))
        common = [i for i in common if i in anc]
    return tuple(skel.bones[i].name for i in common)


def _make_slot(skel: Skeleton, bone: int, parent_slot: int, var_of: Mapping[int, int] | None) -> Slot:
    b = skel.bones[bone]
    C = b.C_world_axis
    K = C if b.parent < 0 else skel.bones[b.parent].C_world_axis.T @ C
    v = C.T @ b.direction_world
    rot = [(b.dof_start + k, "xyz".index(d[1])) for k, d in enumerate(b.dofs) if d in ROTATION_DOFS]
    t_dofs = tuple(b.dof_start + b.dofs.index(t) if t in b.dofs else -1 for t in TRANSLATION_DOFS)
    var_of = var_of or {}
    return Slot(
        bone=bone,
        parent=parent_slot,
        K=tuple(snap(x) for x in K.reshape(-1)),  # type: ignore[arg-type]
        v_axis=tuple(snap(x) for x in v),  # type: ignore[arg-type]
        length=float(b.length),
        l_dof=b.dof_start + b.dofs.index("l") if "l" in b.dofs else -1,
        t_dofs=t_dofs,  # type: ignore[arg-type]
        rot_dofs=tuple(j for j, _ in rot),
        rot_axes=tuple(a for _, a in rot),
        rot_vars=tuple(var_of.get(j, -1) for j, _ in rot),
        t_vars=tuple(var_of.get(j, -1) for j in t_dofs) if bone == 0 else (-1, -1, -1),  # type: ignore[arg-type]
    )


def build_chain(
    skel: Skeleton,
    effectors: Iterable[str],
    start: str | None = None,
    locked: Mapping[str, Iterable[str]] | None = None,
    root_translation: bool = False,
) -> Chain:
    """Resolve names into a :class:`Chain` (cached per skeleton: cheap to call every frame).

    Args:
        skel: The skeleton.
        effectors: Effector bone names.
        start: The last movable bone; default the root.
        locked: ``{bone: {"rx", ...}}``; an empty set locks every DOF of the bone.
        root_translation: Make the root translation DOFs free (needs the root).

    Raises:
        BoneNameError: An unknown bone or DOF token.
        ChainError: ``start`` is not an ancestor of every effector (the message
            lists the valid start bones); two targets for one bone; a whole
            bone locked that has no DOFs.
    """
    eff = tuple(skel.index(e) for e in effectors)
    if not eff:
        raise ChainError("at least one target is needed")
    if len(set(eff)) != len(eff):
        raise ChainError("each effector bone may have only one target")
    s = 0 if start is None else skel.index(start)
    lock: frozenset[int] = frozenset()
    if locked:
        found: set[int] = set()
        for bone, tokens in locked.items():
            b = skel.bone(bone)
            toks = [tokens] if isinstance(tokens, str) else list(tokens)
            if not toks and not b.dofs:
                raise ChainError(f"cannot lock bone {b.name!r}: it has no DOFs")
            for t in toks or b.dofs:
                found.add(skel.dof_index(b.name, t))
        lock = frozenset(found)
    return _cached_chain(skel, (eff, s, lock, bool(root_translation)))


_CACHE_SIZE = 64
_ChainKey = tuple[tuple[int, ...], int, frozenset[int], bool]
_CHAINS: weakref.WeakKeyDictionary[Skeleton, dict[_ChainKey, Chain]] = weakref.WeakKeyDictionary()
"""Per skeleton, its chains by key: a weak mapping (a chain refers to its skeleton weakly, so an
entry goes with its skeleton; the frozen skeleton itself is never written to)."""


def _cached_chain(skel: Skeleton, key: _ChainKey) -> Chain:
    """The chain for ``key``, from a small cache per skeleton (:data:`_CHAINS`).

    A skeleton and its compiled chains are garbage-collected together once the caller drops
    the skeleton. At most ``_CACHE_SIZE`` chains per skeleton, oldest evicted first.
    """
    cache = _CHAINS.get(skel)
    if cache is None:
        cache = _CHAINS[skel] = {}
    chain = cache.get(key)
    if chain is None:
        chain = _build_chain(skel, *key)
        if len(cache) >= _CACHE_SIZE:
            del cache[next(iter(cache))]
        cache[key] = chain
    return chain


def _build_chain(skel: Skeleton, eff: tuple[int, ...], s: int, lock: frozenset[int], root_translation: bool) -> Chain:
    for e in eff:
        if s not in skel.ancestors(e):
            # valid for all effectors together, not just for the one that fails
            valid = ", ".join(chain_start_bones(skel, [skel.bones[i].name for i in eff]))
            raise ChainError(
                f"start bone {skel.bones[s].name!r} is not an ancestor of effector "
                f"{skel.bones[e].name!r}; valid start bones: {valid}"
            )
    if root_translation and s != 0:
        raise ChainError(f"root translation needs a chain that reaches the root; start is {skel.bones[s].name!r}")
    paths = []
    for e in eff:
        anc = skel.ancestors(e)
        paths.append(anc[: anc.index(s) + 1])
    order = {b: k for k, b in enumerate(skel.fk_order)}
    bones = sorted({b for p in paths for b in p}, key=order.__getitem__)

    # Variables: rotation tokens (and the root translation), bone by bone in file
    # order; the free ones (the columns) first.
    free: list[tuple[int, bool]] = []
    fixed: list[int] = []
    for i in bones:
        b = skel.bones[i]
        for k, d in enumerate(b.dofs):
            is_t = i == 0 and d in TRANSLATION_DOFS
            if d in ROTATION_DOFS or is_t:
                j = b.dof_start + k
                if j not in lock and (d in ROTATION_DOFS or root_translation):
                    free.append((j, is_t))
                else:
                    fixed.append(j)
    var_dofs = [j for j, _ in free] + fixed
    var_of = {j: v for v, j in enumerate(var_dofs)}
    slot_of = {b: k for k, b in enumerate(bones)}
    slots = tuple(_make_slot(skel, b, slot_of.get(skel.bones[b].parent, -1), var_of) for b in bones)
    prefix_bones = list(reversed(skel.ancestors(s)[1:]))
    prefix = tuple(_make_slot(skel, b, k - 1, None) for k, b in enumerate(prefix_bones))

    dofs = np.array([j for j, _ in free], dtype=np.int64)
    bone_of_dof = {b.dof_start + k: b.index for b in skel.bones for k in range(len(b.dofs))}
    affects = np.array([[bone_of_dof[int(j)] in set(p) for j in dofs] for p in paths], dtype=bool).reshape(
        len(eff), len(dofs)
    )
    reach = tuple(float(sum(skel.bones[b].length for b in p)) for p in paths)
    arrays = (dofs, affects, np.array(var_dofs, dtype=np.int64), np.array([t for _, t in free], dtype=bool))
    for a in arrays:
        a.flags.writeable = False
    return Chain(
        skeleton_ref=weakref.ref(skel),
        effectors=eff,
        start=s,
        bones=tuple(bones),
        dofs=arrays[0],
        affects=arrays[1],
        var_dofs=arrays[2],
        col_translation=arrays[3],
        reach=reach,
        lower=tuple(float(x) for x in skel.lower_limits()[dofs]),
        upper=tuple(float(x) for x in skel.upper_limits()[dofs]),
        slots=slots,
        prefix=prefix,
        eff_slots=tuple(slot_of[e] for e in eff),
    )
