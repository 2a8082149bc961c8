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

Two evaluators share that data:
    * :func:`python_kernel` generates straight-line Python over floats for
      the chain (constants folded, zero terms dropped). Small numpy calls cost
      about a microsecond each, so for the tens of DOFs of a real body this is
      several times faster than numpy. The same generated text, compiled
      with numpy's ``cos`` and ``sin``, evaluates many *lanes* at once (every
      name a ``(L,)`` array instead of a float): :meth:`Chain.lane_evaluator`,
      the evaluator of batched solves over the frames of a clip.
    * :class:`SerialPlan` evaluates a single-effector chain with numpy: one
      4x4 homogeneous transform per bone, composed by a work-efficient
      parallel prefix scan (``2 log2 n`` vectorised products), so the cost per
      iteration grows about linearly with the chain length.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ik_viewer.errors import ChainError, IKViewerError
from ik_viewer.model.skeleton import ROTATION_DOFS, TRANSLATION_DOFS, Pose, Skeleton

Vec3 = tuple[float, float, float]
Mat9 = tuple[float, float, float, float, float, float, float, float, float]
"""A 3x3 matrix as 9 floats, row-major."""

IDENTITY9: Mat9 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)

#: Chains with more columns than this use the numpy evaluator when they are serial.
NUMPY_MIN_COLUMNS = 80


@dataclass(frozen=True)
class KernelOutputs:
    """What a generated kernel computes besides the effector end points and their rows.

    Attributes:
        points: Chain slot indices whose end points are added, each with 3
            position rows (for example the elbow of a pole target).
        frames: Effector rows ``r`` whose frame ``F = G_b·C_b`` (9 floats,
            row-major) is added, each with 3 angular rows: column ``j`` is the
            world rotation axis ``a_j`` of a rotation DOF that moves the bone, 0
            for the others.
    """

    points: tuple[int, ...] = ()
    frames: tuple[int, ...] = ()

    @property
    def plain(self) -> bool:
        """True when only the effector end points are asked for."""
        return not self.points and not self.frames


PLAIN = KernelOutputs()


def _snap(x: float) -> float:
    """Round float noise such as cos(90°) = 6e-17 to an exact 0 or ±1."""
    for exact in (0.0, 1.0, -1.0):
        if abs(x - exact) < 1e-14:
            return exact
    return float(x)


# --------------------------------------------------------------------------- data


@dataclass(frozen=True)
class _Slot:
    """One bone of a chain (or of the fixed prefix above its start)."""

    bone: int
    parent: int  # slot index in the same list, -1 for the base frame
    K: Mat9  # C_parent^T C_b (root: C_root)
    v_axis: Vec3  # C_b^T unit(direction): the rest direction in the bone's axis frame
    length: float
    l_dof: int  # pose index of the bone's "l" value, or -1
    t_dofs: tuple[int, int, int]  # pose indices of tx, ty, tz (-1: absent)
    rot_dofs: tuple[int, ...]  # pose indices of the rotation tokens, file order
    rot_axes: tuple[int, ...]  # 0, 1, 2 for x, y, z, same order
    rot_vars: tuple[int, ...]  # chain variable of each rotation token (chain slots only)
    t_vars: tuple[int, int, int]  # root in a chain: chain variable of tx, ty, tz (-1: absent)

    @property
    def is_root(self) -> bool:
        return self.bone == 0


@dataclass(frozen=True, eq=False)
class Chain:
    """The DOFs an IK solve moves, resolved once and cached per skeleton.

    Chain *variables* are the values the evaluators read: the columns first
    (variable ``j < n`` is column ``j``), then the chain's locked or fixed
    values.

    Attributes:
        skeleton: The skeleton.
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

    skeleton: Skeleton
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
    slots: tuple[_Slot, ...] = field(repr=False)
    prefix: tuple[_Slot, ...] = field(repr=False)
    eff_slots: tuple[int, ...] = field(repr=False)
    _compiled: dict[object, object] = field(default_factory=dict, repr=False)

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

    def python_kernel(self, outputs: KernelOutputs = PLAIN) -> Callable[..., tuple[tuple[float, ...], Any]]:
        """The generated evaluator ``kernel(q, base, v, jac)`` (compiled on first use).

        See :func:`_generate_kernel`.
        """
        key = "python" if outputs.plain else ("python", outputs)
        k = self._compiled.get(key)
        if k is None:
            k = _generate_kernel(self, outputs)
            self._compiled[key] = k
        return k  # type: ignore[return-value]

    def n_rows(self, outputs: KernelOutputs = PLAIN) -> int:
        """Rows of the kernel's Jacobian: 3 per effector, point and frame."""
        return 3 * (len(self.effectors) + len(outputs.points) + len(outputs.frames))

    def mid_range(self) -> tuple[float, ...]:
        """Per column, the middle of its limits (NaN where a limit is infinite)."""
        m = self._compiled.get("mid_range")
        if m is None:
            m = tuple(
                0.5 * (a + b) if math.isfinite(a) and math.isfinite(b) else math.nan
                for a, b in zip(self.lower, self.upper, strict=True)
            )
            self._compiled["mid_range"] = m
            self._compiled["any_mid_range"] = any(x == x for x in m)
        return m  # type: ignore[return-value]

    @property
    def any_mid_range(self) -> bool:
        """True when some column has a finite range (so a pull to mid-range can act)."""
        self.mid_range()
        return self._compiled["any_mid_range"]  # type: ignore[return-value]

    def base_frame(self, values: Sequence[float]) -> tuple[float, ...]:
        """``F`` and end point of the start bone's parent, from pose values (a list).

        Returns 12 floats: ``F`` row-major, then x y z. For a chain that starts at
        the root, the identity and ``:root position``.
        """
        return self._prefix()(values)

    def _prefix(self) -> Callable[[Any], tuple[Any, ...]]:
        k = self._compiled.get("prefix")
        if k is None:
            k = _generate_prefix(self)
            self._compiled["prefix"] = k
        return k  # type: ignore[return-value]

    def jacobian_index(self, outputs: KernelOutputs = PLAIN) -> NDArray[np.int64]:
        """Several effectors: flat ``(n_rows, n)`` positions of the kernel's Jacobian values."""
        self.python_kernel(outputs)
        key = "jac_index" if outputs.plain else ("jac_index", outputs)
        return self._compiled[key]  # type: ignore[return-value]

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
        kern = self._compiled.get("lanes")
        if kern is None:
            kern = _recompile(self.python_kernel(), self, _LANE_MATH)
            self._compiled["lanes"] = kern
        return LaneEvaluator(self, values, kern)  # type: ignore[arg-type]

    def lane_base_frames(self, values_T: NDArray[np.float64]) -> tuple[Any, ...]:
        """:meth:`base_frame` of every lane: 12 entries, each a ``(L,)`` array or a
        float shared by every lane, from ``values_T`` ``(n_dofs, L)``."""
        k = self._compiled.get("lane_prefix")
        if k is None:
            k = _recompile(self._prefix(), self, _LANE_MATH) if self.prefix else self._prefix()
            self._compiled["lane_prefix"] = k
        return k(values_T)  # type: ignore[operator]

    def serial_plan(self) -> SerialPlan:
        """The numpy evaluator for a serial chain (built on first use)."""
        p = self._compiled.get("numpy")
        if p is None:
            p = SerialPlan(self)
            self._compiled["numpy"] = p
        return p  # type: ignore[return-value]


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


def _make_slot(skel: Skeleton, bone: int, parent_slot: int, var_of: Mapping[int, int] | None) -> _Slot:
    b = skel.bones[bone]
    C = b.C_world_axis
    K = C if b.parent < 0 else skel.bones[b.parent].C_world_axis.T @ C
    v = C.T @ b.direction_world
    rot = [(b.dof_start + k, "xyz".index(d[1])) for k, d in enumerate(b.dofs) if d in ROTATION_DOFS]
    t_dofs = tuple(b.dof_start + b.dofs.index(t) if t in b.dofs else -1 for t in TRANSLATION_DOFS)
    var_of = var_of or {}
    return _Slot(
        bone=bone,
        parent=parent_slot,
        K=tuple(_snap(x) for x in K.reshape(-1)),  # type: ignore[arg-type]
        v_axis=tuple(_snap(x) for x in v),  # type: ignore[arg-type]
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


_CACHE_ATTR = "_ik_chains"
_CACHE_SIZE = 64


def _cached_chain(skel: Skeleton, key: tuple[tuple[int, ...], int, frozenset[int], bool]) -> Chain:
    """The chain for ``key``, from a small cache that lives on the skeleton object.

    Keeping the cache on the skeleton (not in a module-level cache) lets a
    skeleton and its compiled chains be garbage-collected together once the
    caller drops the skeleton. At most ``_CACHE_SIZE`` chains per skeleton,
    oldest evicted first.
    """
    cache: dict[tuple[tuple[int, ...], int, frozenset[int], bool], Chain] | None
    cache = getattr(skel, _CACHE_ATTR, None)
    if cache is None:
        cache = {}
        try:
            object.__setattr__(skel, _CACHE_ATTR, cache)
        except AttributeError:  # a skeleton without a __dict__: no caching
            return _build_chain(skel, *key)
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
        skeleton=skel,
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


def _offset_vectors(slot: _Slot, values: Sequence[float]) -> tuple[Vec3, Vec3]:
    """``(t_b, v_b)``: the bone's translation values and its end offset in its axis frame."""
    t = tuple(values[j] if j >= 0 else 0.0 for j in slot.t_dofs)
    length = slot.length + (values[slot.l_dof] if slot.l_dof >= 0 else 0.0)
    v = (slot.v_axis[0] * length, slot.v_axis[1] * length, slot.v_axis[2] * length)
    return t, v  # type: ignore[return-value]


# --------------------------------------------------------------------------- Python evaluator


class _Emitter:
    """Writes straight-line code in single-assignment form (every value a fresh name)."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.count = 0

    def let(self, expr: str) -> str:
        name = f"v{self.count}"
        self.count += 1
        self.lines.append(f"    {name} = {expr}")
        return name

    def dot(self, terms: Sequence[tuple[str, float]], plus: str | None = None) -> str:
        """``plus + Σ name·coef`` as a name, dropping zero terms; no new name when trivial."""
        parts = [plus] if plus else []
        for name, coef in terms:
            if coef == 0.0:
                continue
            if coef == 1.0:
                parts.append(name)
            elif coef == -1.0:
                parts.append(f"-{name}")
            else:
                parts.append(f"{name} * {coef!r}")
        if not parts:
            return self.let("0.0")
        if len(parts) == 1 and not parts[0].startswith("-"):
            return parts[0]
        return self.let(" + ".join(parts).replace("+ -", "- "))

    def bone(
        self,
        slot: _Slot,
        F: Sequence[str],
        E: Sequence[str],
        angle: Callable[[int], str],
        root_t: Sequence[str] | None,
        on_axis: Callable[[int, list[str], list[str]], None] | None = None,
    ) -> tuple[list[str], list[str], list[str]]:
        """Emit one bone: ``(T after its rotations, start, end)`` as names.

        Args:
            slot: The bone.
            F, E: Names of the parent's ``F`` (9, row-major) and end point (3).
            angle: Expression of the k-th rotation token's angle.
            root_t: Expressions of the root's tx, ty, tz (root only).
            on_axis: Called as ``on_axis(k, axis, start)`` with the world axis of
                token ``k`` (names), before that token's rotation is applied.
        """
        K = slot.K
        T = [self.dot([(F[3 * r + k], K[3 * k + c]) for k in range(3)]) for r in range(3) for c in range(3)]
        if slot.is_root and root_t is not None:
            S = [self.let(f"{E[r]} + {root_t[r]}") if root_t[r] != "0.0" else E[r] for r in range(3)]
        elif max(slot.t_dofs) >= 0:  # translation DOFs of a bone: in its pre-rotation frame
            t = [f"v[{j}]" if j >= 0 else "0.0" for j in slot.t_dofs]
            S = [
                self.let(E[r] + "".join(f" + {T[3 * r + k]} * {t[k]}" for k in range(3) if t[k] != "0.0"))
                for r in range(3)
            ]
        else:
            S = list(E)
        for k in reversed(range(len(slot.rot_axes))):
            a = slot.rot_axes[k]
            if on_axis is not None:
                on_axis(k, [T[a], T[3 + a], T[6 + a]], S)
            ang = angle(k)
            c, s = self.let(f"cos({ang})"), self.let(f"sin({ang})")
            j, m = (a + 1) % 3, (a + 2) % 3
            T = list(T)
            for r in range(3):
                tj, tm = T[3 * r + j], T[3 * r + m]
                T[3 * r + j] = self.let(f"{tj} * {c} + {tm} * {s}")
                T[3 * r + m] = self.let(f"{tm} * {c} - {tj} * {s}")
        if slot.l_dof >= 0:
            length = self.let(f"{slot.length!r} + v[{slot.l_dof}]")
            terms = [[(f"{T[3 * r + k]} * {length}", slot.v_axis[k]) for k in range(3)] for r in range(3)]
        else:
            terms = [[(T[3 * r + k], slot.v_axis[k] * slot.length) for k in range(3)] for r in range(3)]
        end = [self.dot(terms[r], plus=S[r]) for r in range(3)]
        return T, S, end


def _generate_prefix(chain: Chain) -> Callable[[Sequence[float]], tuple[float, ...]]:
    """Generate ``prefix(v) -> (F (9), end (3))`` of the start bone's parent."""
    root = tuple(float(x) for x in chain.skeleton.root_position)
    if not chain.prefix:
        const = (*IDENTITY9, *root)
        return lambda v: const
    em = _Emitter()
    F = [em.let(repr(x)) for x in IDENTITY9]
    E = [em.let(repr(x)) for x in root]
    for slot in chain.prefix:
        t = [f"v[{j}]" if j >= 0 else "0.0" for j in slot.t_dofs]
        F, _, E = em.bone(slot, F, E, lambda k, sl=slot: f"v[{sl.rot_dofs[k]}]", t)  # type: ignore[misc]
    em.lines.append(f"    return ({', '.join(F + E)},)")
    return _compile("prefix", "v", em, chain)


_FLOAT_MATH: dict[str, object] = {"cos": math.cos, "sin": math.sin}
_LANE_MATH: dict[str, object] = {"cos": np.cos, "sin": np.sin}


def _compile(name: str, args: str, em: _Emitter, chain: Chain) -> Callable[..., Any]:
    source = f"def {name}({args}):\n" + "\n".join(em.lines) + "\n"
    return _exec(name, source, chain, _FLOAT_MATH)


def _recompile(fn: Callable[..., Any], chain: Chain, math_ns: dict[str, object]) -> Callable[..., Any]:
    """The same generated function (its source is its ``__doc__``) over other ``cos`` and ``sin``."""
    assert fn.__doc__ is not None
    return _exec(fn.__name__, fn.__doc__, chain, math_ns)


def _exec(name: str, source: str, chain: Chain, math_ns: dict[str, object]) -> Callable[..., Any]:
    namespace = dict(math_ns)
    label = "+".join(chain.skeleton.bones[e].name for e in chain.effectors)
    exec(compile(source, f"<ik {name} {label}>", "exec"), namespace)
    fn = namespace[name]
    fn.__doc__ = source
    return fn  # type: ignore[return-value]


def _slot_moved_by(chain: Chain) -> list[set[int]]:
    """Per chain slot, the slots whose rotations move its end point (itself and its ancestors in the chain)."""
    out: list[set[int]] = []
    for si, slot in enumerate(chain.slots):
        out.append({si} | (out[slot.parent] if slot.parent >= 0 else set()))
    return out


def _generate_kernel(chain: Chain, outputs: KernelOutputs = PLAIN) -> Callable[..., tuple[tuple[float, ...], Any]]:
    """Generate ``kernel(q, base, v, jac) -> (p, jac_values)`` for the chain.

    ``q``: chain variable values (a list); ``base``: :meth:`Chain.base_frame`;
    ``v``: the pose values (a list; read for ``l`` and bone translation DOFs);
    ``p``: effector end points, 3 floats each, then the end points of
    ``outputs.points`` (3 each) and the frames of ``outputs.frames`` (9 each);
    ``jac_values``: None when ``jac`` is false; else for one effector the
    Jacobian as full lists of ``n`` floats (3 position rows, then 3 per point and
    3 angular rows per frame), and for several the entries that can be
    non-zero, at the flat positions :meth:`Chain.jacobian_index` of a
    ``(n_rows, n)`` array.
    """
    em = _Emitter()
    base9 = [f"b{i}" for i in range(9)]
    em.lines.append(f"    {', '.join(base9)}, bx, by, bz = base")
    n = chain.n_columns
    frames: list[list[str]] = []
    ends: list[list[str]] = []
    starts: list[list[str]] = []
    axis_of: dict[int, list[str]] = {}
    slot_of_col: dict[int, int] = {}
    for si, slot in enumerate(chain.slots):
        F = base9 if slot.parent < 0 else frames[slot.parent]
        E = ["bx", "by", "bz"] if slot.parent < 0 else ends[slot.parent]
        root_t = [f"q[{v}]" if v >= 0 else "0.0" for v in slot.t_vars] if slot.is_root else None

        def on_axis(k: int, axis: list[str], start: list[str], slot: _Slot = slot, si: int = si) -> None:
            var = slot.rot_vars[k]
            if var < n:
                axis_of[var] = axis
                slot_of_col[var] = si

        T, S, end = em.bone(slot, F, E, lambda k, sl=slot: f"q[{sl.rot_vars[k]}]", root_t, on_axis)  # type: ignore[misc]
        frames.append(T)
        ends.append(end)
        starts.append(S)
    point_slots = list(chain.eff_slots) + list(outputs.points)
    p = [name for s in point_slots for name in ends[s]]
    p += [name for r in outputs.frames for name in frames[chain.eff_slots[r]]]
    em.lines.append(f"    p = ({', '.join(p)},)")
    em.lines.append("    if not jac:")
    em.lines.append("        return p, None")
    rows: list[list[str]] = [["0.0"] * n for _ in range(chain.n_rows(outputs))]
    root_slot = chain.slots[0] if chain.slots[0].is_root else None
    moved_by = _slot_moved_by(chain)
    for r, ps in enumerate(point_slots):
        P = ends[ps]
        d_of: dict[int, list[str]] = {}
        for col in range(n):
            if chain.col_translation[col]:
                assert root_slot is not None
                rows[3 * r + root_slot.t_vars.index(col)][col] = "1.0"
                continue
            si = slot_of_col[col]
            if si not in moved_by[ps]:
                continue
            if si not in d_of:
                d_of[si] = [em.let(f"{P[i]} - {starts[si][i]}") for i in range(3)]
            dx, dy, dz = d_of[si]
            ax, ay, az = axis_of[col]
            rows[3 * r][col] = f"{ay} * {dz} - {az} * {dy}"
            rows[3 * r + 1][col] = f"{az} * {dx} - {ax} * {dz}"
            rows[3 * r + 2][col] = f"{ax} * {dy} - {ay} * {dx}"
    for f, r in enumerate(outputs.frames):  # angular rows: the rotation axes
        top = 3 * (len(point_slots) + f)
        es = chain.eff_slots[r]
        for col in range(n):
            if not chain.col_translation[col] and slot_of_col[col] in moved_by[es]:
                for i in range(3):
                    rows[top + i][col] = axis_of[col][i]
    em.lines.append("    return p, [")
    if chain.serial:  # full rows: the fast path reads them as lists
        em.lines.extend(f"        [{', '.join(row)}]," for row in rows)
    else:  # several effectors: only the entries that can be non-zero, row-major
        nz = [(i * n + c, rows[i][c]) for i in range(len(rows)) for c in range(n) if rows[i][c] != "0.0"]
        key = "jac_index" if outputs.plain else ("jac_index", outputs)
        chain._compiled[key] = np.array([k for k, _ in nz], dtype=np.int64)
        em.lines.extend(f"        {expr}," for _, expr in nz)
    em.lines.append("    ]")
    return _compile("kernel", "q, base, v, jac", em, chain)


# --------------------------------------------------------------------------- lanes


class LaneEvaluator:
    """FK and the exact Jacobian of ``L`` poses of one chain at once.

    It runs the chain's generated kernel (:meth:`Chain.python_kernel`) once,
    with every name a ``(L,)`` numpy array instead of a float (numpy's ``cos``
    and ``sin``): one formula for both, vectorised over the lane axis, so the
    cost of a call is that of the kernel's few hundred lines, whatever ``L``.

    Args:
        chain: The chain.
        values: ``(L, n_dofs)`` pose values, radians (each lane's base frame,
            ``l`` and bone translation values come from them).
        kernel: The kernel compiled over numpy.
    """

    def __init__(self, chain: Chain, values: NDArray[np.float64], kernel: Callable[..., Any]) -> None:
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
        """``(L, 12)``: each lane's :meth:`Chain.base_frame` (``F`` row-major, then the point)."""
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


# --------------------------------------------------------------------------- numpy evaluator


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
    the start point of bone ``b``. The token axes come from the pre-rotation
    frame ``P = F_parent K_b``: ``P e`` for the last token, ``P R_2 e`` and
    ``P R_2 R_1 e`` for the earlier ones.
    """

    def __init__(self, chain: Chain) -> None:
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
        self.trans_cols = np.flatnonzero(chain.col_translation)
        root = chain.slots[0] if chain.slots[0].is_root else None
        self.root_t_vars = np.array([v for v in root.t_vars if v >= 0] if root else [], dtype=np.int64)
        self.root_t_axes = np.array([a for a, v in enumerate(root.t_vars) if v >= 0] if root else [], dtype=np.int64)
        self.trans_axes = np.array([root.t_vars.index(int(c)) for c in self.trans_cols] if root else [], dtype=np.int64)
        self.eye = np.broadcast_to(np.eye(3), (B, 3, 3, 3))

    def constants(
        self, values: Sequence[float]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Per-solve ``(H, base, v_eff)``: nodes with their start offsets, the base
        transform (the start bone's parent), the effector's end offset."""
        chain = self.chain
        B = len(chain.slots)
        H = np.zeros((B, 4, 4))
        H[:, 3, 3] = 1.0
        prev_v: Vec3 = (0.0, 0.0, 0.0)
        for b, slot in enumerate(chain.slots):
            t, v = _offset_vectors(slot, values)
            if not slot.is_root:
                H[b, :3, 3] = np.array(prev_v) + self.K[b] @ np.array(t)
            prev_v = v
        f = chain.base_frame(values)
        base = np.eye(4)
        base[:3, :3] = np.array(f[:9]).reshape(3, 3)
        base[:3, 3] = f[9:]
        return H, base, np.array([*prev_v, 1.0])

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
        frames = np.stack([P @ R21, P @ R2, P])  # axis frame of token slot 0, 1, 2
        a = frames[self.col_slot, self.col_bone, :, self.col_axis]  # (n_rot, 3)
        d = p - W[self.col_bone, :3, 3]
        J = np.zeros((3, self.chain.n_columns))
        J[0, self.col_index] = a[:, 1] * d[:, 2] - a[:, 2] * d[:, 1]
        J[1, self.col_index] = a[:, 2] * d[:, 0] - a[:, 0] * d[:, 2]
        J[2, self.col_index] = a[:, 0] * d[:, 1] - a[:, 1] * d[:, 0]
        if self.trans_cols.size:
            J[self.trans_axes, self.trans_cols] = 1.0
        return p, J


# --------------------------------------------------------------------------- public Jacobian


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
        effectors, start, locked, root_translation: As for :func:`build_chain`.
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
