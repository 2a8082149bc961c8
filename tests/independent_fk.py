"""An independent FK for tests: the original C++ framework's per-bone local frames.

It shares no code with ik_viewer.model.fk: plain Python lists, a recursive walk, and
the framework's form ``R_b = R_parent (C_parent^-1 C_b) M_b``,
``end = start + R_b (C_b^-1 d_b)`` instead of ``G_b = G_parent C_b M_b C_b^-1``.
It reads only the skeleton's raw data (axis frames, directions, lengths, dof
tokens) and covers rotation DOFs and root translation, which is all real files use.
"""

from __future__ import annotations

import math

Mat = list[list[float]]


def _mul(a: Mat, b: Mat) -> Mat:
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def _vec(a: Mat, v: list[float]) -> list[float]:
    return [sum(a[i][k] * v[k] for k in range(3)) for i in range(3)]


def _t(a: Mat) -> Mat:
    return [[a[j][i] for j in range(3)] for i in range(3)]


def _rot(axis: str, rad: float) -> Mat:
    c, s = math.cos(rad), math.sin(rad)
    if axis == "x":
        return [[1, 0, 0], [0, c, -s], [0, s, c]]
    if axis == "y":
        return [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    return [[c, -s, 0], [s, c, 0], [0, 0, 1]]


def _dof_rotation(tokens, values) -> Mat:
    out: Mat = [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]
    for t, v in zip(tokens, values):
        if t[0] == "r":
            out = _mul(_rot(t[1], v), out)
    return out


def end_points(skel, values) -> dict[str, list[float]]:
    """World end point of every bone, by name, for pose ``values`` (radians)."""
    values = [float(v) for v in values]
    bones = skel.bones
    root = bones[0]
    rv = dict(zip(root.dofs, values[root.dof_slice]))
    C_root = root.C_world_axis.tolist()
    R_root = _mul(C_root, _dof_rotation(root.dofs, values[root.dof_slice]))
    pos = [float(root_p) + rv.get(t, 0.0) for root_p, t in zip(skel.root_position, ("tx", "ty", "tz"))]
    out = {"root": pos}
    children: dict[int, list[int]] = {}
    for b in bones[1:]:
        children.setdefault(b.parent, []).append(b.index)

    def walk(parent: int, R_parent: Mat, C_parent: Mat, start: list[float]) -> None:
        for i in children.get(parent, []):
            b = bones[i]
            C = b.C_world_axis.tolist()
            R = _mul(_mul(R_parent, _mul(_t(C_parent), C)), _dof_rotation(b.dofs, values[b.dof_slice]))
            d = [float(c) * b.length for c in b.direction_world]
            end = [s + o for s, o in zip(start, _vec(R, _vec(_t(C), d)))]
            out[b.name] = end
            walk(i, R, C, end)

    walk(0, R_root, C_root, pos)
    return out
