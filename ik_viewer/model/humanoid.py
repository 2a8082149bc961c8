"""Which bone of a skeleton is which part of a human body: names first, then the tree.

A *role* is a body segment: ``"hips"`` (the pelvis), ``"neck"``, ``"head"``, and per side
(``left``, ``right``) ``f"{side}_{part}"`` for each of :data:`SIDE_PARTS`. A role's bone is the
model's bone whose segment is that body part (an ASF bone runs from its start to its end; a BVH
joint's bone from the joint to its next joint), so ``left_thigh`` is CMU's ``lfemur``,
MotionBuilder's and Mixamo's ``LeftUpLeg`` and Biovision's ``LeftHip``.

How the bones are found (:func:`find_humanoid`):

* A name is read as ``[prefix:]`` + a side (``Left``/``Right``, ``l``/``r`` before a known part, or
  ``_l``/``.L``/``_left`` after it) + a part, case and separators aside; a side or centre word
  between separators before a known part reads so too (VRoid's ``J_Bip_L_UpperLeg``, ``J_Bip_C_Head``,
  3ds Max's ``Bip01_L_Thigh``). Where nearly every bone's name ends in ``_N`` with no number twice
  (an exporter's node index, as Sketchfab's ``J_Bip_L_UpperLeg_105``), the number is dropped first.
  BVH helper bones (``Bone.helper``) are never a role.
* Each limb is found from its middle: the forearm (``radius``, ``ForeArm``, ``LowerArm``, ``Elbow``)
  and the shin (``tibia``, ``Leg``, ``LowerLeg``, ``Knee``, ``Calf``, ``Shin``) by name; the bone
  above it is the upper arm or thigh, the one above that the clavicle (unless it is where the
  spine branches), the bone below is the hand or foot and the one below that the toes. So an old
  Biovision ``LeftShoulder`` (the upper arm there) and a MotionBuilder ``LeftShoulder`` (the
  clavicle) both come out right, by the chain and not the name alone.
* Without such names, the legs are the two longest chains hanging below the root, on either side
  of it (``+x`` is the left, as in CMU and Mixamo files); the arms the chains to the leaves reaching
  farthest out on either side, branching off the trunk well above the hips (the upper arm and the
  forearm their two longest bones in a row; Khronos's CesiumMan), and the head the highest leaf above
  where they branch.
* The pelvis is the bone where the legs and the spine meet (their lowest common bone), not always
  the file's root: a *ground root* above it (Bandai's ``joint_Root``, an engine's ``Reference`` or
  ``root`` at the floor) is told from it by that shape, and by name where the legs are not found.
* The spine is every bone from the pelvis (exclusive) to where the arms and the neck branch off
  (inclusive), the neck the first bone after it towards the head.

:func:`metres_per_unit` sizes a skeleton by its legs, the one rule of units for the whole package.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from .fk import bone_frames, rest_height
from .skeleton import Skeleton

SIDES = ("left", "right")
SIDE_PARTS = ("clavicle", "upper_arm", "forearm", "hand", "thigh", "shin", "foot", "toes")
ROLES = ("hips", "neck", "head", *(f"{s}_{p}" for s in SIDES for p in SIDE_PARTS))

FOREARM_NAMES = frozenset({"radius", "forearm", "lowerarm", "elbow"})
SHIN_NAMES = frozenset({"tibia", "leg", "lowerleg", "knee", "calf", "shin"})
HEAD_NAMES = frozenset({"head"})
#: Names of a root above the pelvis that carries a game engine's root motion (read without side).
GROUND_ROOT_NAMES = frozenset({"root", "jointroot", "reference", "ground", "rootmotion", "armature", "origin"})
#: Every side part a name may carry after its side (to read a leading ``l``/``r`` as a side only before one of these).
_KNOWN_PARTS = FOREARM_NAMES | SHIN_NAMES | {
    "clavicle", "collar", "shoulder", "humerus", "arm", "upperarm", "wrist", "hand", "femur", "upleg", "upperleg",
    "thigh", "hip", "hipjoint", "foot", "ankle", "toes", "toe", "toebase", "forefoot", "ball", "thumb", "fingers",
}  # fmt: skip

#: The length ratios of hand to forearm and foot to shin above which a file's limb bones are
#: taken to be named by the joints they end at (:func:`_start_named`).
ARM_END_NAMED = 0.9
LEG_END_NAMED = 0.6
#: ... and (legs) the bone below points within this angle of the named one at rest.
LEG_END_NAMED_DEG = 35.0

#: A bone below the shin shorter than this share of it is an ankle stub (a BVH whose ``LeftFoot``
#: runs a short way down from the ankle and whose ``LeftForeFoot`` is the foot), not the foot.
ANKLE_STUB = 0.12

LEG_LENGTH_M = 0.86
"""Thigh plus shin of an adult (a 1.75 m person), metres: what a leg is sized against."""
CMU_METRES_PER_UNIT = 0.0254 / 0.45
"""CMU's unit (``length 0.45``: lengths ÷ 0.45 are inches), also the unit of CMU's BVH conversions."""
UNIT_CANDIDATES = (1.0, 0.1, 0.01, 0.001, 0.0254, CMU_METRES_PER_UNIT)
"""Metres per unit a rig may be in: m, dm, cm, mm, inches and CMU's."""
HEIGHT_M = 1.7
"""The rest height of an adult, metres: what a skeleton without legs is sized against."""
HEIGHT_UNITS = (1.0, 0.1, 0.01, 0.001, 0.0254)
"""The units a skeleton without legs may be in (m, dm, cm, mm, inches): CMU's is told by its legs."""

_SEPARATED_SUFFIX = re.compile(r"^(.*?)[_.\s-](left|right|l|r)$", re.IGNORECASE)
_SEPARATORS = re.compile(r"[_.\s-]+")
_SIDE_WORDS = {"l": "left", "left": "left", "r": "right", "right": "right"}
_CENTRE_WORDS = frozenset({"c", "m", "center", "centre", "mid", "middle"})
_INDEX_SUFFIX = re.compile(r"^(.+?)_(\d+)$")
#: The share of a skeleton's bone names that must end in distinct ``_N`` for the numbers to be read as an
#: exporter's node indices and dropped (:func:`_index_suffixes`).
INDEX_SUFFIX_SHARE = 0.9
#: Arms found by shape branch off the trunk at least this share of the legs' length above the hips.
ARM_BRANCH_HEIGHT = 0.4


def read_name(name: str) -> tuple[str | None, str]:
    """``(side, part)`` of a bone name: side ``"left"``, ``"right"`` or None, the part lower-case
    without separators or a ``Joint`` ending (``"mixamorig:LeftUpLeg"`` → ``("left", "upleg")``,
    ``"lfemur"`` → ``("left", "femur")``, ``"thigh_R"`` → ``("right", "thigh")``,
    ``"LeftKneeJoint"`` → ``("left", "knee")``, ``"Head"`` → ``(None, "head")``)."""
    side, part = _split_side(name.rsplit(":", 1)[-1])
    if part.endswith("joint") and len(part) > len("joint"):
        part = part[: -len("joint")]
    return side, part


def _split_side(base: str) -> tuple[str | None, str]:
    m = _SEPARATED_SUFFIX.match(base)
    if m and m.group(1):
        return ("left" if m.group(2).lower().startswith("l") else "right"), _squash(m.group(1))
    words = [w for w in _SEPARATORS.split(base) if w]
    for k, word in enumerate(words[:-1]):
        rest = _squash("".join(words[k + 1 :]))
        if word.lower() in _SIDE_WORDS and rest in _KNOWN_PARTS:
            return _SIDE_WORDS[word.lower()], rest
        if word.lower() in _CENTRE_WORDS and rest in _KNOWN_PARTS | HEAD_NAMES:
            return None, rest
    flat = _squash(base)
    for side in SIDES:
        if flat.startswith(side) and len(flat) > len(side):
            return side, flat[len(side) :]
        if flat.endswith(side) and len(flat) > len(side):
            return side, flat[: -len(side)]
    if flat[:1] in ("l", "r") and flat[1:] in _KNOWN_PARTS:
        return ("left" if flat[0] == "l" else "right"), flat[1:]
    return None, flat


def _squash(text: str) -> str:
    return re.sub(r"[^a-z0-9]", "", text.lower())


@dataclass(frozen=True)
class Humanoid:
    """The roles found on one skeleton.

    Attributes:
        roles: ``{role: bone index}`` for each role found (see :data:`ROLES`); ``"hips"`` is the pelvis.
        spine: Bone indices from the pelvis (exclusive) up to where the arms and the neck branch
            off (inclusive), lowest first; no helper bones. Empty when not found.
        ground: The root when it is a ground root above the pelvis, else None.
    """

    roles: Mapping[str, int] = field(default_factory=dict)
    spine: tuple[int, ...] = ()
    ground: int | None = None

    @property
    def pelvis(self) -> int:
        """The pelvis bone (the root unless a ground root is above it)."""
        return self.roles.get("hips", 0)

    def limbs(self) -> dict[str, bool]:
        """``{limb: found}`` for the four limbs (an upper and a lower segment each), the spine and the head."""
        out = {}
        for side in SIDES:
            out[f"{side} arm"] = f"{side}_upper_arm" in self.roles and f"{side}_forearm" in self.roles
            out[f"{side} leg"] = f"{side}_thigh" in self.roles and f"{side}_shin" in self.roles
        out["spine"] = bool(self.spine)
        out["head"] = "head" in self.roles
        return out

    def bone(self, role: str) -> int | None:
        """The bone index of a role, or None when the skeleton has none."""
        if role not in ROLES:
            raise ValueError(f"unknown role {role!r}; roles: {', '.join(ROLES)}")
        return self.roles.get(role)

    def leg(self, side: str) -> tuple[int, ...]:
        """``(thigh, shin, foot[, toes])`` of one side as far as found in order, or ``()``."""
        out = []
        for part in ("thigh", "shin", "foot", "toes"):
            i = self.roles.get(f"{side}_{part}")
            if i is None:
                break
            out.append(i)
        return tuple(out)


def find_humanoid(skel: Skeleton) -> Humanoid:
    """The roles of a skeleton's bones, by the module docstring's rules."""
    tree = _Tree(skel)
    roles: dict[str, int] = {"hips": 0}
    branches: list[int] = []
    for side in SIDES:
        forearm = tree.named(FOREARM_NAMES, side)
        if forearm is not None:
            _arm(roles, branches, tree, side, _start_named(tree, forearm, ARM_END_NAMED))
        shin = tree.named(SHIN_NAMES, side)
        if shin is not None:
            _leg(roles, tree, side, _start_named(tree, shin, LEG_END_NAMED, LEG_END_NAMED_DEG))
    if not any(f"{s}_shin" in roles for s in SIDES):
        for side, shin in _legs_by_shape(tree).items():
            _leg(roles, tree, side, shin)
    head = tree.named(HEAD_NAMES, None)
    if not any(f"{s}_forearm" in roles for s in SIDES):
        arms = _arms_by_shape(tree, roles)
        for side, forearm in arms.items():
            _arm(roles, branches, tree, side, forearm)
        if head is None and arms:
            head = _head_by_shape(tree, roles)
    if head is not None:
        roles["head"] = head
    tops = branches + ([head] if head is not None else [])
    pelvis, ground = _pelvis(tree, roles, tops)
    roles["hips"] = pelvis
    spine = _spine(tree, tops, pelvis)
    if spine and head is not None:
        neck = tree.next_towards(spine[-1], head)
        if neck is not None and neck != head:
            roles["neck"] = neck
    return Humanoid(roles, spine, ground)


def _arm(roles: dict[str, int], branches: list[int], tree: _Tree, side: str, forearm: int) -> None:
    """An arm's roles from its forearm up (the upper arm, a clavicle with one child) and down (the hand);
    where it branches off the trunk goes to ``branches``."""
    roles[f"{side}_forearm"] = forearm
    upper = tree.up(forearm)
    if upper is not None:
        roles[f"{side}_upper_arm"] = upper
        clavicle = tree.up(upper)
        if clavicle is not None and len(tree.kids(clavicle)) == 1:
            roles[f"{side}_clavicle"] = clavicle
            clavicle = tree.up(clavicle)
        branches.append(0 if clavicle is None else clavicle)
    _below(roles, tree, forearm, ("hand",), side)


def _arms_by_shape(tree: _Tree, roles: dict[str, int]) -> dict[str, int]:
    """Without arm names, on a skeleton whose two legs are found: ``{side: forearm}`` of the chains to the
    leaves reaching farthest out on either side of the hips at rest (``+x`` the left), outside the legs;
    each chain is the bones below where the two sides' chains (or a leg) meet, and it must branch off at
    least :data:`ARM_BRANCH_HEIGHT` of the legs' length above the hips (a crab's claws do not). The upper
    arm and the forearm are the chain's two longest bones in a row."""
    skel = tree.skel
    thighs = [roles[f"{s}_thigh"] for s in SIDES if f"{s}_thigh" in roles]
    shins = [roles[f"{s}_shin"] for s in SIDES if f"{s}_shin" in roles]
    if len(thighs) < 2 or len(shins) < 2:
        return {}
    rest = bone_frames(skel, skel.rest_pose().values)
    legs = {j for t in thighs for j in skel.subtree(t)}
    hips = rest.start_world[thighs].mean(axis=0)
    leg = float(np.mean([skel.bones[i].length for i in thighs + shins])) * 2.0
    leaves = [i for i in range(1, len(skel.bones)) if tree.real[i] and not tree.kids(i) and i not in legs]
    tips: dict[str, int] = {}
    for side, sign in (("left", 1.0), ("right", -1.0)):
        mine = [i for i in leaves if sign * (rest.end_world[i, 0] - hips[0]) > 0]
        if mine:
            tips[side] = max(mine, key=lambda i: (sign * (rest.end_world[i, 0] - hips[0]), -i))
    if len(tips) < 2:
        return {}
    trunk = set(skel.ancestors(tips["left"])) & set(skel.ancestors(tips["right"]))
    trunk |= {j for t in thighs for j in skel.ancestors(t)}
    out: dict[str, int] = {}
    for side, tip in tips.items():
        chain = [j for j in reversed(skel.ancestors(tip)) if tree.real[j] and j not in trunk]  # the top first
        if len(chain) < 2 or not rest.start_world[chain[0], 1] - hips[1] >= ARM_BRANCH_HEIGHT * leg > 0:
            return {}
        k = max(
            range(len(chain) - 1), key=lambda k: (skel.bones[chain[k]].length + skel.bones[chain[k + 1]].length, -k)
        )
        out[side] = chain[k + 1]
    return out


def _head_by_shape(tree: _Tree, roles: dict[str, int]) -> int | None:
    """The highest leaf at rest outside the limbs, above where the arms branch off (None without one)."""
    skel = tree.skel
    limbs = {
        j for s in SIDES for p in ("thigh", "upper_arm") if f"{s}_{p}" in roles for j in skel.subtree(roles[f"{s}_{p}"])
    }
    rest = bone_frames(skel, skel.rest_pose().values)
    shoulders = min(rest.start_world[roles[f"{s}_upper_arm"], 1] for s in SIDES if f"{s}_upper_arm" in roles)
    leaves = [
        i
        for i in range(1, len(skel.bones))
        if tree.real[i] and not tree.kids(i) and i not in limbs and rest.end_world[i, 1] > shoulders
    ]
    return max(leaves, key=lambda i: (rest.end_world[i, 1], -i)) if leaves else None


def _index_suffixes(names: list[str], real: list[bool]) -> list[str]:
    """The names without a trailing ``_N`` where at least :data:`INDEX_SUFFIX_SHARE` of the real bones'
    names end in one and no number comes twice (an exporter's node indices), else as they are."""
    found = [_INDEX_SUFFIX.match(n) for n, r in zip(names, real) if r]
    numbered = [m.group(2) for m in found if m]
    if not numbered or len(numbered) < INDEX_SUFFIX_SHARE * len(found) or len(set(numbered)) < len(numbered):
        return names
    return [m.group(1) if (m := _INDEX_SUFFIX.match(n)) else n for n in names]


def _pelvis(tree: _Tree, roles: dict[str, int], tops: list[int]) -> tuple[int, int | None]:
    """``(pelvis, ground root or None)``: the lowest bone both thighs and the spine's top hang from; when that
    is below the root, the root is a ground root. Without legs, a root
    named as a ground root (:data:`GROUND_ROOT_NAMES`) with one child has the pelvis as that child."""
    skel = tree.skel
    legs = [roles[f"{s}_thigh"] for s in SIDES if f"{s}_thigh" in roles]
    hang = legs + tops[:1] if legs else []
    if len(hang) >= 2:
        common = set.intersection(*(set(skel.ancestors(i)) for i in hang))
        low = max(common, key=lambda i: skel.depths[i])
        while low and not tree.real[low]:
            low = skel.bones[low].parent
        if low:
            return low, 0
        return 0, None
    kids = tree.kids(0)
    if tree.read[0][1] in GROUND_ROOT_NAMES and len(kids) == 1:
        return kids[0], 0
    return 0, None


class _Tree:
    """The skeleton's tree with BVH helper bones skipped over."""

    def __init__(self, skel: Skeleton) -> None:
        self.skel = skel
        self.real = [not b.helper for b in skel.bones]
        self.read = [read_name(name) for name in _index_suffixes([b.name for b in skel.bones], self.real)]

    def up(self, i: int) -> int | None:
        """The nearest real bone above ``i`` other than the root, or None."""
        p = self.skel.bones[i].parent
        while p > 0 and not self.real[p]:
            p = self.skel.bones[p].parent
        return p if p > 0 else None

    def kids(self, i: int) -> list[int]:
        """The real bones right below ``i`` (through helpers)."""
        out: list[int] = []
        for c in self.skel.children(i):
            out.extend([c] if self.real[c] else self.kids(c))
        return out

    def down(self, i: int) -> int | None:
        """The next bone of a limb below ``i``: its one child, or of several the one with most below it;
        a twist bone (``ForearmTwist``) is passed through."""
        below = self.kids(i)
        if not below:
            return None
        nxt = max(below, key=lambda c: (self.size(c), -c))
        return (self.down(nxt) or nxt) if "twist" in self.read[nxt][1] else nxt

    def size(self, i: int) -> int:
        """Bones in the subtree of ``i`` (itself included), counted without recursion (a chain may be
        thousands deep)."""
        count, stack = 0, [i]
        while stack:
            count += 1
            stack.extend(self.skel.children(stack.pop()))
        return count

    def named(self, names: frozenset[str], side: str | None) -> int | None:
        """The highest real bone of that side whose part is one of ``names`` (a ``Leg`` below a
        ``LowerLeg`` is not the shin)."""
        hits = [i for i, (s, part) in enumerate(self.read) if i and self.real[i] and s == side and part in names]
        return min(hits, key=lambda i: (self.skel.depths[i], i)) if hits else None

    def next_towards(self, top: int, target: int) -> int | None:
        """The first real bone below ``top`` on the way to ``target``."""
        path = self.skel.ancestors(target)
        if top not in path:
            return None
        below = [j for j in reversed(path[: path.index(top)]) if self.real[j]]
        return below[0] if below else None


def _start_named(tree: _Tree, middle: int, ratio: float, within_deg: float | None = None) -> int:
    """The limb's middle bone (forearm, shin) found by name, or the one below it when the file names
    each bone by the joint it ends at (an ASF whose ``LeftKnee`` runs from the hip to the knee): then
    the bone below is nearly as long as it (``ratio`` of its length or more), where a hand or a foot is
    much shorter than the forearm or shin above it, and (``within_deg``: a leg) points the same way at
    rest within that angle, as a thigh and a shin do and a shin and a foot do not (a stylised
    mannequin's foot is as long as its shin)."""
    nxt = tree.down(middle)
    bones = tree.skel.bones
    if nxt is None or not bones[nxt].length >= ratio * bones[middle].length > 0:
        return middle
    if within_deg is not None:
        cos = float(np.dot(bones[nxt].direction_world, bones[middle].direction_world))
        if cos < math.cos(math.radians(within_deg)):
            return middle
    return nxt


def _below(roles: dict[str, int], tree: _Tree, start: int, parts: tuple[str, ...], side: str) -> None:
    """The bones of ``parts`` one after the other down the limb from ``start``."""
    i: int | None = start
    for part in parts:
        i = tree.down(i) if i is not None else None
        if i is None:
            return
        roles[f"{side}_{part}"] = i


def _leg(roles: dict[str, int], tree: _Tree, side: str, shin: int) -> None:
    roles[f"{side}_shin"] = shin
    thigh = tree.up(shin)
    if thigh is not None:
        roles[f"{side}_thigh"] = thigh
    bones = tree.skel.bones
    below = tree.down(shin)
    if below is not None and bones[below].length < ANKLE_STUB * bones[shin].length and tree.down(below) is not None:
        _below(roles, tree, below, ("foot", "toes"), side)  # an ankle stub: the foot is the bone after it
    else:
        _below(roles, tree, shin, ("foot", "toes"), side)


def _spine(tree: _Tree, tops: list[int], pelvis: int) -> tuple[int, ...]:
    """Pelvis (exclusive) to the lowest bone every one of ``tops`` hangs from, no helpers."""
    if len(tops) < 2:
        return ()
    paths = [set(tree.skel.ancestors(t)) for t in tops]
    top = max(set.intersection(*paths), key=lambda i: tree.skel.depths[i])
    out = []
    i: int | None = top if top and tree.real[top] else (tree.up(top) if top else None)
    while i is not None and i != pelvis:
        out.append(i)
        i = tree.up(i)
    if pelvis not in tree.skel.ancestors(top):
        return ()
    return tuple(reversed(out))


def _legs_by_shape(tree: _Tree) -> dict[str, int]:
    """Without names: ``{side: shin}`` of the chains that end lowest below the root, one each side of it
    (``+x`` the left): the bone two above the chain's tip when it is four deep, else one above."""
    skel = tree.skel
    rest = bone_frames(skel, skel.rest_pose().values)
    ends = rest.end_world
    leaves = [i for i in range(1, len(skel.bones)) if tree.real[i] and not tree.kids(i) and ends[i, 1] < ends[0, 1]]
    out: dict[str, int] = {}
    for side, sign in (("left", 1.0), ("right", -1.0)):
        mine = [i for i in leaves if sign * (ends[i, 0] - ends[0, 0]) > 0]
        if not mine:
            continue
        leaf = min(mine, key=lambda i: (ends[i, 1], i))
        chain = [j for j in skel.ancestors(leaf) if j and tree.real[j]]  # the tip first
        if len(chain) >= 3:
            out[side] = chain[2] if len(chain) >= 4 else chain[1]
    return out


def leg_length(skel: Skeleton) -> float | None:
    """Mean thigh plus shin length over the legs found, file units; None without both bones of a leg."""
    legs = []
    h = find_humanoid(skel)
    for side in SIDES:
        thigh, shin = h.roles.get(f"{side}_thigh"), h.roles.get(f"{side}_shin")
        if thigh is not None and shin is not None:
            legs.append(skel.bones[thigh].length + skel.bones[shin].length)
    legs = [v for v in legs if v > 0]
    return float(np.mean(legs)) if legs else None


def metres_per_unit(skel: Skeleton) -> float:
    """Metres per file unit of a skeleton: the one rule of units (the viewer, the solver, the edits, glTF).

    An ASF with ``length 0.45`` is CMU's (its lengths ÷ 0.45 are inches). Otherwise the unit of
    :data:`UNIT_CANDIDATES` that makes the legs (thigh plus shin) nearest :data:`LEG_LENGTH_M`, so a
    CMU-sized BVH conversion gets CMU's unit and a rig in metres, centimetres or inches its own. A
    skeleton without legs is sized by its rest height, nearest :data:`HEIGHT_M` in one of
    :data:`HEIGHT_UNITS` (as the viewer's display scale always was); one of no size is 1.
    """
    if skel.length_unit is not None and abs(skel.length_unit - 0.45) < 1e-9:
        return CMU_METRES_PER_UNIT
    leg = leg_length(skel)
    size, wanted, units = (
        (leg, LEG_LENGTH_M, UNIT_CANDIDATES) if leg is not None else (rest_height(skel), HEIGHT_M, HEIGHT_UNITS)
    )
    if not size > 0:
        return 1.0
    return min(units, key=lambda s: abs(math.log(size * s / wanted)))
