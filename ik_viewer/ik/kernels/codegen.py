"""The generated evaluator: straight-line Python for one chain's FK and exact Jacobian.

:func:`generate_kernel` writes the chain's FK (the per-bone form of
:mod:`ik_viewer.ik.chain`'s docstring) and its Jacobian columns
``a_i × (p − start_b)`` as single-assignment Python over floats, constants
folded and zero terms dropped. Each generator returns a :class:`Kernel`: the
function with the source it was compiled from; :meth:`Kernel.over`
runs the same text over numpy's ``cos`` and ``sin``, so every name is a ``(L,)`` lane
array (:class:`~ik_viewer.ik.kernels.lane.LaneEvaluator`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ik_viewer.ik.layout import IDENTITY9, PLAIN, ChainLayout, KernelOutputs, Slot

KernelFn = Callable[..., tuple[tuple[Any, ...], Any]]
"""``kernel(q, base, v, jac) -> (p, jac_values)``: see :func:`generate_kernel`."""


@dataclass(frozen=True)
class Kernel:
    """A generated function and the source it was compiled from.

    Attributes:
        name: The function's name in ``source`` (``"kernel"``, ``"normal"``, ``"points"``, ``"prefix"``).
        source: The generated Python text, one ``def``.
        filename: The label its code objects carry (``<ik kernel rhumerus+rhand>``), for tracebacks.
        fn: The compiled function, over the math functions it was compiled with.
    """

    name: str
    source: str = field(repr=False)
    filename: str
    fn: Callable[..., Any] = field(repr=False, compare=False)

    def over(self, math_ns: dict[str, object]) -> Kernel:
        """The same source compiled over other ``cos``, ``sin`` and ``sqrt`` (:data:`LANE_MATH`: numpy's, for lanes)."""
        return _exec(self.name, self.source, self.filename, math_ns)


class _Emitter:
    """Writes straight-line code in single-assignment form (every value a fresh name)."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.count = 0
        self.jac_lines: list[str] = []  # lines kept aside by _emit_rows, emitted later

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
        slot: Slot,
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


def generate_prefix(chain: ChainLayout) -> Kernel:
    """Generate ``prefix(v) -> (F (9), end (3))`` of the start bone's parent (a chain from the root:
    a constant, the identity and the root position)."""
    root = tuple(float(x) for x in chain.skeleton.root_position)
    if not chain.prefix:
        const = (*IDENTITY9, *root)
        return _exec("prefix", f"def prefix(v):\n    return {const!r}\n", "<ik prefix root>", FLOAT_MATH)
    em = _Emitter()
    F = [em.let(repr(x)) for x in IDENTITY9]
    E = [em.let(repr(x)) for x in root]
    for slot in chain.prefix:
        t = [f"v[{j}]" if j >= 0 else "0.0" for j in slot.t_dofs]
        F, _, E = em.bone(slot, F, E, lambda k, sl=slot: f"v[{sl.rot_dofs[k]}]", t)  # type: ignore[misc]
    em.lines.append(f"    return ({', '.join(F + E)},)")
    return _compile("prefix", "v", em, chain)


FLOAT_MATH: dict[str, object] = {"cos": math.cos, "sin": math.sin, "sqrt": math.sqrt}
LANE_MATH: dict[str, object] = {"cos": np.cos, "sin": np.sin, "sqrt": np.sqrt}


def _compile(name: str, args: str, em: _Emitter, chain: ChainLayout) -> Kernel:
    source = f"def {name}({args}):\n" + "\n".join(em.lines) + "\n"
    label = "+".join(chain.skeleton.bones[e].name for e in chain.effectors)
    return _exec(name, source, f"<ik {name} {label}>", FLOAT_MATH)


def _exec(name: str, source: str, filename: str, math_ns: dict[str, object]) -> Kernel:
    namespace = dict(math_ns)
    exec(compile(source, filename, "exec"), namespace)
    fn: Callable[..., Any] = namespace[name]  # type: ignore[assignment]
    return Kernel(name, source, filename, fn)


def _slot_moved_by(chain: ChainLayout) -> list[set[int]]:
    """Per chain slot, the slots whose rotations move its end point (itself and its ancestors in the chain)."""
    out: list[set[int]] = []
    for si, slot in enumerate(chain.slots):
        out.append({si} | (out[slot.parent] if slot.parent >= 0 else set()))
    return out


def _emit_rows(
    chain: ChainLayout, outputs: KernelOutputs, with_rows: bool = True
) -> tuple[_Emitter, list[str], list[list[str]]]:
    """The FK and Jacobian of :func:`generate_kernel` as names: ``(emitter, p, rows)``, ``rows[i][c]`` the
    expression of entry ``(i, c)`` (``"0.0"`` where it is zero for every pose; no rows without ``with_rows``)."""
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

        def on_axis(k: int, axis: list[str], start: list[str], slot: Slot = slot, si: int = si) -> None:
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
    if not with_rows:
        return em, p, []
    rows: list[list[str]] = [["0.0"] * n for _ in range(chain.n_rows(outputs))]
    root_slot = chain.slots[0] if chain.slots[0].is_root else None
    moved_by = _slot_moved_by(chain)
    mark = len(em.lines)  # the Jacobian's lines from here on: kept aside, emitted after the outputs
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
    em.jac_lines = em.lines[mark:]
    del em.lines[mark:]
    for f, r in enumerate(outputs.frames):  # angular rows: the rotation axes
        top = 3 * (len(point_slots) + f)
        es = chain.eff_slots[r]
        for col in range(n):
            if not chain.col_translation[col] and slot_of_col[col] in moved_by[es]:
                for i in range(3):
                    rows[top + i][col] = axis_of[col][i]
    return em, p, rows


def generate_kernel(chain: ChainLayout, outputs: KernelOutputs = PLAIN) -> tuple[Kernel, NDArray[np.int64] | None]:
    """Generate ``kernel(q, base, v, jac) -> (p, jac_values)`` for the chain, and its Jacobian index.

    ``q``: chain variable values (a list); ``base``: :meth:`Chain.base_frame`;
    ``v``: the pose values (a list; read for ``l`` and bone translation DOFs);
    ``p``: effector end points, 3 floats each, then the end points of
    ``outputs.points`` (3 each) and the frames of ``outputs.frames`` (9 each);
    ``jac_values``: None when ``jac`` is false; else for one effector the
    Jacobian as full lists of ``n`` floats (3 position rows, then 3 per point and
    3 angular rows per frame), and for several the entries that can be
    non-zero, at the flat positions of a ``(n_rows, n)`` array: the index
    returned with the kernel (None for one effector).
    """
    em, _, rows = _emit_rows(chain, outputs)
    n = chain.n_columns
    em.lines.append("    if not jac:")
    em.lines.append("        return p, None")
    em.lines.extend(em.jac_lines)
    em.lines.append("    return p, [")
    index = None
    if chain.serial:  # full rows: the fast path reads them as lists
        em.lines.extend(f"        [{', '.join(row)}]," for row in rows)
    else:  # several effectors: only the entries that can be non-zero, row-major
        nz = [(i * n + c, rows[i][c]) for i in range(len(rows)) for c in range(n) if rows[i][c] != "0.0"]
        index = np.array([k for k, _ in nz], dtype=np.int64)
        index.flags.writeable = False
        em.lines.extend(f"        {expr}," for _, expr in nz)
    em.lines.append("    ]")
    return _compile("kernel", "q, base, v, jac", em, chain), index


NormalKernelFn = Callable[..., tuple[Any, ...]]
"""``normal(q, base, v, sc, goal, eps) -> (p, e, d2, err, eqs)``: see :func:`generate_normal_kernel`."""


def generate_normal_kernel(chain: ChainLayout, mids: Sequence[float], scaled: bool) -> Kernel:
    """Generate ``normal(q, base, v, sc, goal, eps) -> (p, e, d2, err, eqs)`` for a serial chain: its FK,
    the error to a position target and the normal equations of a damped least-squares step in the
    columns scaled by ``sc``, so that a solver iteration takes one call and no per-column Python.

    ``q``, ``base``, ``v``: as for :func:`generate_kernel`; ``sc``: ``n`` column scales
    ``s_j = 1/√k_j`` (read only with ``scaled``; without, every ``s_j`` is 1); ``goal``: the
    target ``(x, y, z)``; ``eps``: the tolerance. Returns the end point ``p`` (3 floats), the
    error ``e = goal − p`` (3 floats), ``d2 = |e|²`` and ``err = √d2``; ``eqs`` is None when
    ``err < eps`` (the target is met: no Jacobian is computed), else ``(x, y, z, A, c, u)``:
    ``x``, ``y``, ``z`` the rows of ``J·S`` (lists of ``n``); ``A`` the upper triangle of
    ``(JS)(JS)ᵀ`` row-major, ``(a00, a01, a02, a11, a12, a22)``, each entry summed over the
    columns in order (what ``sum(map(mul, row, row'))`` gives); ``u`` the scaled mid-range pull
    per column, ``s_j(θ_mid,j − θ_j)`` (0 where ``mids[j]`` is NaN: no finite range), so the pull
    of gain ``g`` is ``z = g·u`` in the scaled columns; ``c = (JS)·u`` (3 floats), so the
    residual the pull leaves to the task is ``e − g·c``.
    """
    if not chain.serial:
        raise ValueError("the normal-equations kernel takes a serial chain")
    em, p, rows = _emit_rows(chain, PLAIN)
    em.lines.append("    gx, gy, gz = goal")
    em.lines.append(f"    ex = gx - {p[0]}")
    em.lines.append(f"    ey = gy - {p[1]}")
    em.lines.append(f"    ez = gz - {p[2]}")
    em.lines.append("    d2 = ex * ex + ey * ey + ez * ez")
    em.lines.append("    err = sqrt(d2)")
    em.lines.append("    if err < eps:")
    em.lines.append("        return p, (ex, ey, ez), d2, err, None")
    em.lines.extend(em.jac_lines)
    n = chain.n_columns
    if scaled and n:
        em.lines.append(f"    {', '.join(f's{j}' for j in range(n))}{',' if n == 1 else ''} = sc")
    cols: list[list[str]] = []
    for row in rows:
        out = []
        for j, expr in enumerate(row):
            if expr == "0.0":
                out.append("0.0")
            elif not scaled:
                out.append(expr if expr == "1.0" else em.let(expr))
            else:
                out.append(f"s{j}" if expr == "1.0" else em.let(f"({expr}) * s{j}"))
        cols.append(out)

    def total(pairs: list[tuple[str, str]]) -> str:
        terms = [f"{a} * {b}" for a, b in pairs if a != "0.0" and b != "0.0"]
        return " + ".join(terms) if terms else "0.0"

    A = [total(list(zip(cols[i], cols[k], strict=True))) for i, k in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))]
    u = []
    for j, m in enumerate(mids):
        if m != m:
            u.append("0.0")
        else:
            u.append(em.let(f"({m!r} - q[{j}]) * s{j}" if scaled else f"{m!r} - q[{j}]"))
    c = [total(list(zip(cols[i], u, strict=True))) for i in range(3)]
    em.lines.append(f"    A = ({', '.join(A)})")
    em.lines.append(f"    c = ({', '.join(c)})")
    cols_t = ", ".join(f"[{', '.join(col)}]" for col in cols)
    em.lines.append(f"    return p, (ex, ey, ez), d2, err, ({cols_t}, A, c, [{', '.join(u)}])")
    return _compile("normal", "q, base, v, sc, goal, eps", em, chain)


@lru_cache(maxsize=32)
def generate_step(n: int, scaled: bool, pulled: bool) -> Kernel:
    """Generate ``step(x, y, z, u, sc, y0, y1, y2, g) -> d``, the update of a damped least-squares step
    from the normal equations of :func:`generate_normal_kernel` (``n`` columns), unrolled:
    ``d_j = (x_j·y0 + y_j·y1 + z_j·y2 + g·u_j)·s_j``, the pull term only when ``pulled``, the scale
    ``s_j`` (``sc``) only when ``scaled`` (``x``, ``y``, ``z``, ``u``: lists of ``n``; ``y0 y1 y2``:
    ``(JSSJᵀ + λ²I)⁻¹`` times the residual). The same floats as the loop over the columns it replaces,
    without its per-column tuple."""
    lines = []
    for arg, local, used in (
        ("x", "a", True),
        ("y", "b", True),
        ("z", "c", True),
        ("u", "m", pulled),
        ("sc", "s", scaled),
    ):
        if used and n:
            lines.append(f"    {', '.join(f'{local}{j}' for j in range(n))}{',' if n == 1 else ''} = {arg}")
    terms = []
    for j in range(n):
        t = f"a{j} * y0 + b{j} * y1 + c{j} * y2" + (f" + g * m{j}" if pulled else "")
        terms.append(f"({t}) * s{j}" if scaled else t)
    lines.append(f"    return [{', '.join(terms)}]")
    source = "def step(x, y, z, u, sc, y0, y1, y2, g):\n" + "\n".join(lines) + "\n"
    return _exec("step", source, f"<ik step {n}>", {})


@lru_cache(maxsize=32)
def generate_normal_sums(n: int) -> Kernel:
    """Generate ``sums(x, y, z, u) -> (A, c)``, the normal equations of rows ``x``, ``y``, ``z`` (lists of
    ``n``) and pull ``u`` as :func:`generate_normal_kernel` gives them (``A`` the upper triangle of the
    rows' products, ``c`` the rows times ``u``), unrolled: each entry ``0 + p_0 + p_1 + …`` in column order,
    the floats of ``sum(map(mul, row, row'))``. For rows with columns zeroed (the active set's)."""
    lines = [f"    {', '.join(f'{k}{j}' for j in range(n))}{',' if n == 1 else ''} = {k}" for k in "xyzu" if n]

    def total(a: str, b: str) -> str:
        return " + ".join(["0", *(f"{a}{j} * {b}{j}" for j in range(n))])

    A = ", ".join(total(a, b) for a, b in (("x", "x"), ("x", "y"), ("x", "z"), ("y", "y"), ("y", "z"), ("z", "z")))
    c = ", ".join(total(a, "u") for a in "xyz")
    lines.append(f"    return ({A}), ({c})")
    source = "def sums(x, y, z, u):\n" + "\n".join(lines) + "\n"
    return _exec("sums", source, f"<ik normal sums {n}>", {})


def generate_points(chain: ChainLayout, outputs: KernelOutputs) -> Kernel:
    """Generate ``points(q, base, v) -> p``: the FK of :func:`generate_kernel` alone (no Jacobian), its
    ``p`` (the effectors' end points, then those of ``outputs.points`` and the frames)."""
    em, _, _ = _emit_rows(chain, outputs, with_rows=False)
    em.lines.append("    return p")
    return _compile("points", "q, base, v", em, chain)
