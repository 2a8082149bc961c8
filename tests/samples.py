"""Where the real sample files are, and small inline files, for the tests to import."""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import strategies as st

from ik_viewer import Skeleton, load_asf
from ik_viewer.model.rotations import euler_matrix
from ik_viewer.model.skeleton import Bone
from ik_viewer.resources import default_skeleton_path, samples_dir

REPO = Path(__file__).resolve().parents[1]
SAMPLES = samples_dir()

# (asf, amc or None) pairs of the real files, relative to SAMPLES.
REAL_PAIRS = [
    ("nctu_hw3/skeleton.asf", "nctu_hw3/IK.amc"),
    ("nctu_hw3/skeleton.asf", "nctu_hw2/running.amc"),
    ("cmu_07/07-walk.asf", "cmu_07/07_05-walk.amc"),
    ("crlf_walk/walk.asf", "crlf_walk/walk_01.amc"),
    ("endorphin/skeleton.asf", "endorphin/walking.amc"),
    ("tabs/test.asf", "tabs/test.amc"),
]
REAL_SKELETONS = sorted({a for a, _ in REAL_PAIRS})


def sample(rel: str) -> Path:
    """Path of a real sample file; skips the test when the samples folder is absent."""
    path = SAMPLES / rel
    if not path.exists():
        pytest.skip(f"real ASF/AMC samples not found at {SAMPLES} (set IK_VIEWER_SAMPLES)")
    return path


@cache
def humanoid() -> Skeleton:
    """The bundled humanoid, loaded once (tests never change it: skeletons are frozen)."""
    return load_asf(default_skeleton_path())


MINI_ASF = """\
:version 1.10
:name mini
:units
  mass 1.0
  length 1.0
  angle deg
:root
  order TX TY TZ RX RY RZ
  axis XYZ
  position 0 0 0
  orientation 0 0 0
:bonedata
  begin
    id 1
    name upper
    direction 0 1 0
    length 2
    axis 0 0 0 XYZ
    dof rx ry rz
    limits (-90 90)
           (-90 90)
           (-90 90)
  end
  begin
    id 2
    name lower
    direction 1 0 0
    length 1
    axis 0 0 90 XYZ
    dof rx
    limits (0 150)
  end
:hierarchy
  begin
    root upper
    upper lower
  end
"""


def asf_text(
    bones: str,
    hierarchy: list[str],
    name: str = "test",
    *,
    root_order: str = "TX TY TZ RX RY RZ",
    root_axis: str = "XYZ",
    position: str = "0 0 0",
    orientation: str = "0 0 0",
) -> str:
    """A complete inline ASF around a ``:bonedata`` block.

    Args:
        bones: The ``begin ... end`` blocks, indented or not (they are dedented
            and re-indented by two spaces).
        hierarchy: ``"parent child ..."`` lines, e.g. ``["root a", "a b"]``.
        name: The ``:name``.
        root_order, root_axis, position, orientation: The ``:root`` fields.

    Units are ``length 1`` and ``angle deg``.
    """
    import textwrap

    body = textwrap.indent(textwrap.dedent(bones).strip("\n"), "  ")
    links = "\n".join(f"    {line}" for line in hierarchy)
    return (
        f":version 1.10\n:name {name}\n:units\n  length 1\n  angle deg\n"
        f":root\n  order {root_order}\n  axis {root_axis}\n  position {position}\n  orientation {orientation}\n"
        f":bonedata\n{body}\n:hierarchy\n  begin\n{links}\n  end\n"
    )


# ---- BVH ---------------------------------------------------------------------

BVH_SAMPLES = samples_dir("bvh")

# Every file of the BVH samples folder (tests/test_bvh_real_files.py checks the list is complete).
BVH_FILES = [
    "bvh_example.bvh",
    "bvh_test2.bvh",
    "bvh_test3.bvh",
    "cmu_12_01_walk.bvh",
    "full_precision_frame_time.bvh",
    "rotation_first_root.bvh",
    "standard_skeleton.bvh",
]

# Every ASF/AMC pair of the samples: REAL_PAIRS and the two whole motions.
ALL_PAIRS = REAL_PAIRS + [
    ("cmu_11/11.asf", "cmu_11/11_01.amc"),
    ("charleston/charleston.asf", "charleston/charleston1.amc"),
]


def bvh_sample(rel: str) -> Path:
    """Path of a real BVH sample file; skips the test when the BVH samples folder is absent."""
    path = BVH_SAMPLES / rel
    if not path.exists():
        pytest.skip(f"real BVH samples not found at {BVH_SAMPLES} (set IK_VIEWER_BVH_SAMPLES)")
    return path


def bvh_text(hierarchy: str, frames: list[str], frame_time: str = "0.04") -> str:
    """A complete inline BVH: ``HIERARCHY``, the given ROOT block(s), then MOTION.

    Args:
        hierarchy: The ``ROOT ... { ... }`` text, indented or not.
        frames: One string of values per frame line.
        frame_time: The ``Frame Time`` text, written as given.
    """
    import textwrap

    body = textwrap.dedent(hierarchy).strip("\n")
    lines = "".join(f"{f}\n" for f in frames)
    return f"HIERARCHY\n{body}\nMOTION\nFrames: {len(frames)}\nFrame Time: {frame_time}\n{lines}"


#: The CHANNELS of a root that moves and turns, and of a joint that turns, as most inline files here write them.
ROOT6 = "6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"
ZXY = "3 Zrotation Xrotation Yrotation"


#: A joint for :func:`bvh_tree`: ``(name, OFFSET, CHANNELS, below)``, where ``below`` is the joints under it,
#: or the OFFSET of the End Site that ends its branch.
BvhJoint = tuple[str, str, str, "str | list[BvhJoint]"]


def bvh_tree(root: BvhJoint) -> str:
    """The ``ROOT`` block of a hierarchy, for :func:`bvh_text`; two spaces a level."""

    def block(joint: BvhJoint, depth: int) -> list[str]:
        name, offset, channels, below = joint
        pad = "  " * depth
        lines = [f"{pad}{'JOINT' if depth else 'ROOT'} {name}", f"{pad}{{", f"{pad}  OFFSET {offset}"]
        lines.append(f"{pad}  CHANNELS {channels}")
        if isinstance(below, str):
            lines += [f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {below}", f"{pad}  }}"]
        else:
            for child in below:
                lines += block(child, depth + 1)
        return lines + [f"{pad}}}"]

    return "\n".join(block(root, 0))


def bvh_chain(*joints: tuple[str, str, str], end: str) -> str:
    """The ``ROOT`` block of a serial chain, for :func:`bvh_text`: ``(name, OFFSET, CHANNELS)`` per joint from the
    root down, each the child of the one before, and the End Site's OFFSET ``end`` (:func:`bvh_tree`)."""
    below: str | list[BvhJoint] = end
    for name, offset, channels in reversed(joints):
        below = [(name, offset, channels, below)]
    assert not isinstance(below, str), "a chain has a joint"
    return bvh_tree(below[0])


# ---- humanoid rigs with other naming schemes -----------------------------------

#: ``{role: name}`` of a Mixamo rig (names as Mixamo writes them, before the ``mixamorig:`` prefix).
MIXAMO_NAMES = {
    "hips": "Hips", "spine": "Spine", "spine1": "Spine1", "spine2": "Spine2", "neck": "Neck", "head": "Head",
    "clavicle": "{S}Shoulder", "upper_arm": "{S}Arm", "forearm": "{S}ForeArm", "hand": "{S}Hand",
    "finger": "{S}HandIndex1", "thigh": "{S}UpLeg", "shin": "{S}Leg", "foot": "{S}Foot", "toes": "{S}ToeBase",
}  # fmt: skip
#: The same of an old Biovision rig, whose ``LeftShoulder`` is the upper arm and ``LeftHip`` the thigh.
BIOVISION_NAMES = {
    "hips": "Hips", "spine": "Chest", "spine1": "Chest2", "spine2": "Chest3", "neck": "Neck", "head": "Head",
    "clavicle": "{S}Collar", "upper_arm": "{S}Shoulder", "forearm": "{S}Elbow", "hand": "{S}Wrist",
    "finger": "{S}Finger", "thigh": "{S}Hip", "shin": "{S}Knee", "foot": "{S}Ankle", "toes": "{S}Toe",
}  # fmt: skip


def humanoid_bvh(names: dict[str, str], prefix: str = "", metres: float = 0.01, frames: int = 2) -> str:
    """A standing humanoid as BVH text (Y up, facing +Z, the left side at +X, an A-pose-like rest),
    with the joints named by ``names`` (``{S}`` is ``Left``/``Right``) behind ``prefix``, in units of
    ``metres`` per unit (0.01: centimetres). Every frame is the rest pose."""

    def n(role: str, side: str = "") -> str:
        return prefix + names[role].replace("{S}", side)

    def v(*xyz: float) -> str:
        return " ".join(f"{c / metres:.6g}" for c in xyz)

    def chain(parts: list[tuple[str, tuple[float, float, float]]], side: str, end: tuple[float, float, float]) -> str:
        text, close = "", ""
        for role, offset in parts:
            text += f"JOINT {n(role, side)}\n{{\nOFFSET {v(*offset)}\nCHANNELS 3 Zrotation Xrotation Yrotation\n"
            close += "}\n"
        return text + f"End Site\n{{\nOFFSET {v(*end)}\n}}\n" + close

    def leg(side: str, x: float) -> str:
        parts = [("thigh", (x * 0.09, -0.05, 0.0)), ("shin", (0.0, -0.44, 0.0)), ("foot", (0.0, -0.42, 0.0)),
                 ("toes", (0.0, -0.06, 0.13))]  # fmt: skip
        return chain(parts, side, (0.0, 0.0, 0.06))

    def arm(side: str, x: float) -> str:
        parts = [("clavicle", (x * 0.03, 0.12, 0.0)), ("upper_arm", (x * 0.15, 0.0, 0.0)),
                 ("forearm", (x * 0.27, -0.08, 0.0)), ("hand", (x * 0.24, -0.06, 0.0)),
                 ("finger", (x * 0.09, 0.0, 0.0))]  # fmt: skip
        return chain(parts, side, (x * 0.04, 0.0, 0.0))

    spine = [("spine", (0.0, 0.1, 0.0)), ("spine1", (0.0, 0.12, 0.0)), ("spine2", (0.0, 0.12, 0.0))]
    body = "".join(f"JOINT {n(r)}\n{{\nOFFSET {v(*o)}\nCHANNELS 3 Zrotation Xrotation Yrotation\n" for r, o in spine)
    body += arm("Left", 1.0) + arm("Right", -1.0)
    body += f"JOINT {n('neck')}\n{{\nOFFSET {v(0, 0.16, 0)}\nCHANNELS 3 Zrotation Xrotation Yrotation\n"
    body += f"JOINT {n('head')}\n{{\nOFFSET {v(0, 0.1, 0)}\nCHANNELS 3 Zrotation Xrotation Yrotation\n"
    body += f"End Site\n{{\nOFFSET {v(0, 0.18, 0)}\n}}\n}}\n}}\n" + "}\n" * len(spine)
    root = (
        f"ROOT {n('hips')}\n{{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
        + body + leg("Left", 1.0) + leg("Right", -1.0) + "}\n"
    )  # fmt: skip
    n_values = 6 + 3 * (len(spine) + 2 + 2 * 5 + 2 * 4)
    first = [f"0 {0.97 / metres:.6g} 0"] + ["0"] * (n_values - 3)
    return bvh_text(root, [" ".join(first)] * frames, "0.0333333")


# ---- random skeletons (hypothesis) ---------------------------------------------

UNIT = st.floats(-1, 1, allow_nan=False)
ANGLE = st.floats(-math.pi, math.pi, allow_nan=False)


@st.composite
def random_skeletons(
    draw: st.DrawFn,
    max_bones: int,
    root_dofs: st.SearchStrategy[tuple[str, ...]],
    bone_dofs: st.SearchStrategy[list[str]],
) -> Skeleton:
    """Random ASF-style skeletons: 1 to ``max_bones`` bones under the root, each with a random
    parent before it, direction, length and axis frame (any order), DOFs from ``bone_dofs``
    (the root's from ``root_dofs``), no limits."""
    n = draw(st.integers(1, max_bones))
    root = tuple(draw(root_dofs))
    bones = [
        Bone(
            "root",
            0,
            -1,
            np.zeros(3),
            0.0,
            euler_matrix("xyz", draw(st.tuples(ANGLE, ANGLE, ANGLE))),
            root,
            np.full((len(root), 2), [-np.inf, np.inf]),
            0,
        )
    ]
    start = len(root)
    for i in range(1, n + 1):
        d = np.array(draw(st.tuples(UNIT, UNIT, UNIT)))
        if np.linalg.norm(d) < 1e-3:
            d = np.array([0.0, 1.0, 0.0])
        dofs = tuple(draw(bone_dofs))
        bones.append(
            Bone(
                f"b{i}",
                i,
                draw(st.integers(0, i - 1)),
                d / np.linalg.norm(d),
                draw(st.floats(0.01, 10)),
                euler_matrix(draw(st.permutations("xyz")), draw(st.tuples(ANGLE, ANGLE, ANGLE))),
                dofs,
                np.full((len(dofs), 2), [-np.inf, np.inf]),
                start,
            )
        )
        start += len(dofs)
    return Skeleton(bones=tuple(bones), root_position=np.array(draw(st.tuples(UNIT, UNIT, UNIT))))


# ---- large skeletons (tests/test_big_skeletons.py, benchmarks/bench_load.py) -------------


def chain_bvh(n: int, frames: int = 2) -> str:
    """A BVH chain of ``n`` joints (``J0`` to ``J{n-1}``, each one unit above its parent), End Site last."""
    lines = ["ROOT J0", "{", "OFFSET 0 0 0", f"CHANNELS {ROOT6}"]
    for i in range(1, n):
        lines += [f"JOINT J{i}", "{", "OFFSET 0 1 0", f"CHANNELS {ZXY}"]
    lines += ["End Site", "{", "OFFSET 0 1 0", "}"] + ["}"] * n
    return bvh_text("\n".join(lines), [" ".join(["0"] * (6 + 3 * (n - 1)))] * frames, "0.033333")


def end_sites_bvh(n: int, frames: int = 2) -> str:
    """A BVH root joint ``Hips`` with ``n`` End Sites at different offsets (helpers ``Hips_end``, ``Hips_end_2``...)."""
    lines = ["ROOT Hips", "{", "OFFSET 0 0 0", f"CHANNELS {ROOT6}"]
    for i in range(n):
        lines += ["End Site", "{", f"OFFSET {i % 7} 1 {i % 5}", "}"]
    return bvh_text("\n".join(lines + ["}"]), [" ".join(["0"] * 6)] * frames, "0.033333")


def chain_asf(n: int) -> str:
    """An ASF chain: the root and bones ``b1`` to ``b{n-1}``, each one unit long, straight up."""
    out = [":version 1.10", ":name chain", ":units", "  mass 1.0", "  length 1.0", "  angle deg", ":root"]
    out += ["  order TX TY TZ RX RY RZ", "  axis XYZ", "  position 0 0 0", "  orientation 0 0 0", ":bonedata"]
    for i in range(1, n):
        out += ["  begin", f"    id {i}", f"    name b{i}", "    direction 0 1 0", "    length 1"]
        out += [
            "    axis 0 0 0 XYZ",
            "    dof rx ry rz",
            "    limits (-180 180)",
            "      (-180 180)",
            "      (-180 180)",
            "  end",
        ]
    out += [":hierarchy", "  begin", "    root b1"] + [f"    b{i} b{i + 1}" for i in range(1, n - 1)] + ["  end"]
    return "\n".join(out) + "\n"


RIGS = samples_dir("rigs")
CHARACTERS = samples_dir("characters")
#: The glTF characters of ../shared/characters the tests read (relative to CHARACTERS).
CHARACTER_FILES = [
    "CesiumMan.glb",
    "Kenney_platformer_character.glb",
    "SimpleSkin.gltf",
    "KayKit_Mannequin/manny_med_mod.gltf",
    "VRoid_AnimeBoy/scene.gltf",
]


def rig_sample(rel: str) -> Path:
    """Path of a real BVH from ../shared/rigs (one per rig family of other studios); skips the test when absent."""
    path = RIGS / rel
    if not path.exists():
        pytest.skip(f"real rig files not found at {RIGS} (set IK_VIEWER_RIGS)")
    return path


def character_sample(rel: str) -> Path:
    """Path of a real glTF character from ../shared/characters; skips the test when absent."""
    path = CHARACTERS / rel
    if not path.exists():
        pytest.skip(f"real glTF characters not found at {CHARACTERS} (set IK_VIEWER_CHARACTERS)")
    return path
