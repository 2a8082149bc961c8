"""A plain BVH reader and FK straight from BVH.md, and every sample checked against it.

The reference shares no code with ik_viewer: a recursive token parser and, per
frame and per joint, ``G_j = G_parent · T(t_j) · R_j`` with 4x4 matrices, ``t_j``
the OFFSET with each channelled component replaced by its position channel (as
Blender reads it; ``rule="add"`` adds the channels instead, as some other tools
do), ``R_j`` the product of the rotation channels in the order listed (the first
outermost). A joint's position is the translation of ``G_j``; an End Site's is
``G_j · OFFSET``. The BVH tests import :func:`parse`,
:func:`positions` and :func:`check_against_reference` from here; its own tests are
``tests/formats/test_bvh_reference.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

import ik_viewer
from ik_viewer.model.fk import bone_frames


@dataclass
class RefJoint:
    name: str
    parent: int
    offset: np.ndarray
    channels: list[str] = field(default_factory=list)
    end_sites: list[np.ndarray] = field(default_factory=list)


def parse(text: str) -> tuple[list[RefJoint], np.ndarray, str]:
    """Joints (every root's, depth first), the frame values ``(n_frames, n_channels)`` and the Frame Time text."""
    toks = text.replace("{", " { ").replace("}", " } ").split()
    pos = 0

    def take() -> str:
        nonlocal pos
        pos += 1
        return toks[pos - 1]

    joints: list[RefJoint] = []

    def block(name: str, parent: int) -> None:
        me = len(joints)
        joints.append(RefJoint(name, parent, np.zeros(3)))
        assert take() == "{"
        while True:
            t = take()
            if t == "}":
                return
            if t == "OFFSET":
                joints[me].offset = np.array([float(take()) for _ in range(3)])
            elif t == "CHANNELS":
                joints[me].channels = [take() for _ in range(int(take()))]
            elif t == "JOINT":
                block(take(), me)
            elif t == "End":
                assert take() == "Site" and take() == "{" and take() == "OFFSET"
                joints[me].end_sites.append(np.array([float(take()) for _ in range(3)]))
                assert take() == "}"
            else:
                raise AssertionError(t)

    assert take() == "HIERARCHY"
    while toks[pos] == "ROOT":
        take()
        block(take(), -1)
    assert take() == "MOTION" and take() == "Frames:"
    n_frames = int(take())
    assert take() == "Frame" and take() == "Time:"
    frame_time = take()
    values = np.array([float(v) for v in toks[pos:]])
    return joints, values.reshape(n_frames, -1), frame_time


def _rot(axis: str, deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    m = np.eye(4)
    i, j = {"X": (1, 2), "Y": (2, 0), "Z": (0, 1)}[axis]
    m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
    return m


def positions(
    joints: list[RefJoint], frame: np.ndarray, rule: str = "replace"
) -> tuple[list[np.ndarray], list[list[np.ndarray]]]:
    """World position of every joint and of every End Site of every joint, for one frame line.

    ``rule``: position channels replace OFFSET's components (``"replace"``, Blender's) or add to them (``"add"``).
    """
    G: list[np.ndarray] = []
    k = 0
    ends: list[list[np.ndarray]] = []
    for j in joints:
        t = j.offset.copy()
        R = np.eye(4)
        for ch in j.channels:
            v = frame[k]
            k += 1
            if ch.endswith("position"):
                axis = "XYZ".index(ch[0])
                t[axis] = v if rule == "replace" else t[axis] + v
            else:
                R = R @ _rot(ch[0], v)
        T = np.eye(4)
        T[:3, 3] = t
        g = (G[j.parent] if j.parent >= 0 else np.eye(4)) @ T @ R
        G.append(g)
        ends.append([(g @ np.append(e, 1.0))[:3] for e in j.end_sites])
    return [g[:3, 3] for g in G], ends


def model_points(skel: ik_viewer.Skeleton, values: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, list]]:
    """From the model: each joint's position (its bone's start) and its End Sites (bone or helper ends).

    ``values`` is ``(n_frames, n_dofs)``; the result arrays are ``(n_frames, 3)``.
    """
    fr = bone_frames(skel, values)
    joints = {b.name: fr.start_world[:, b.index] for b in skel.bones if not b.helper}
    ends: dict[str, list] = {}
    for b in skel.bones:
        if b.helper:
            continue
        kids = skel.children(b.index)
        if not kids:
            ends[b.name] = [fr.end_world[:, b.index]]
        else:
            ends[b.name] = [fr.end_world[:, c] for c in kids if skel.bones[c].helper == "end"]
    return joints, ends


def check_against_reference(
    text: str, skel: ik_viewer.Skeleton, motion: ik_viewer.Motion, tol: float, rule: str = "replace"
) -> None:
    """Every joint and End Site of the first root, every frame, within ``tol`` of the reference (by ``rule``)."""
    joints, values, _ = parse(text)
    n_first = next((i for i, j in enumerate(joints) if i and j.parent < 0), len(joints))
    got_joints, got_ends = model_points(skel, motion.values)
    assert len(motion) == values.shape[0]
    has_child = {j.parent for j in joints}
    for f in range(values.shape[0]):
        want, want_ends = positions(joints, values[f], rule)
        for i, (j, p, e) in enumerate(zip(joints[:n_first], want, want_ends)):
            np.testing.assert_allclose(got_joints[j.name][f], p, rtol=0, atol=tol, err_msg=j.name)
            got = [q[f] for q in got_ends[j.name]]
            if not e and i not in has_child:  # a leaf without an End Site: its bone ends where it starts
                e = [p]
            assert len(got) == len(e), j.name
            for a, b in zip(got, e):
                np.testing.assert_allclose(a, b, rtol=0, atol=tol, err_msg=f"{j.name} End Site")


def size_of(points: np.ndarray) -> float:
    """The skeleton's size: the largest extent of a set of points ``(..., 3)``."""
    flat = points.reshape(-1, 3)
    return float(np.ptp(flat, axis=0).max()) or 1.0
