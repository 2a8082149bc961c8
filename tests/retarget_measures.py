"""Independent measures of a retarget: joint world positions from the files alone, then the issue's numbers.

Nothing here asks ik_viewer which bone is which or where a joint is. A BVH is read with
:func:`bvh_reference.parse` and its joints placed by a vectorised FK written here from BVH.md
(``G_j = G_parent · T(t_j) · R_j``, the position channels replacing OFFSET's components); an ASF/AMC
pose through :func:`independent_fk.end_points`. Which joint is the pelvis, a hip, a knee... is a
table per rig family (:data:`RIGS`), written from the files by hand, and each rig's length unit is
the one its SOURCES.txt states.

The measures (:func:`measure`), each over the frames given:

* segment directions: arms (shoulder to elbow, elbow to wrist), legs (hip to knee, knee to ankle),
  the spine (pelvis to the neck's base), the pelvis line (left hip to right hip) and the shoulder
  line (left shoulder to right shoulder), p95 of the angle between the source's and the target's;
* the sole: each foot's lowest point, each point less its height above the foot's lowest one when
  the rig stands at rest (so that a rig whose ankle is 8 cm up stands on its toes' 0 cm), in metres:
  its median over the source's planted frames (the source's is its floor), the lowest planted target
  sole below that floor (``sink_m``; no lower than 2 cm under the source's own lowest planted sole,
  ``source_sink_m``: a source whose planted soles dip 4 cm under their median is followed there), and
  the target's lowest sole below the source's lowest (``below_source_m``);
* planted frames of the source (a foot's sole within 5 cm of its own floor and slower than 0.3 m/s),
  and over them each foot's horizontal slide per frame (of its least-moving point);
* the root path: the pelvis's horizontal travel, and the largest gap between the target's pelvis
  path and the source's scaled by the ratio of leg lengths (each measured here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from bvh_reference import parse
from independent_fk import end_points

CMU = 0.0254 / 0.45

#: Generic points of a body: the pelvis, per side (l_, r_) hip, knee, ankle, toe (the toe joint, absent on
#: rigs without toes) and tip (the foot's far end), shoulder, elbow, wrist; the neck's base.
SIDE_POINTS = ("hip", "knee", "ankle", "toe", "tip", "shoulder", "elbow", "wrist")


@dataclass(frozen=True)
class Rig:
    """Where each generic point is in one rig family's files: ``("j", name)`` a BVH joint, ``("e", name)``
    its End Site, ``("a", bone)`` an ASF bone's end; ``{S}`` is the side's spelling (``sides``)."""

    points: dict[str, tuple[str, str]]
    sides: tuple[str, str]
    metres: float


def _bvh_rig(names: dict[str, str], sides: tuple[str, str], metres: float, tip_end: str) -> Rig:
    pts = {k: ("j", v) for k, v in names.items()}
    pts["tip"] = ("e", tip_end)
    return Rig(pts, sides, metres)


MIXAMO = dict(pelvis="{P}Hips", neck="{P}Neck", hip="{P}{S}UpLeg", knee="{P}{S}Leg", ankle="{P}{S}Foot",
              toe="{P}{S}ToeBase", shoulder="{P}{S}Arm", elbow="{P}{S}ForeArm", wrist="{P}{S}Hand")  # fmt: skip
RIGS: dict[str, Rig] = {
    "bandai": _bvh_rig(
        dict(
            pelvis="Hips",
            neck="Neck",
            hip="UpperLeg_{S}",
            knee="LowerLeg_{S}",
            ankle="Foot_{S}",
            toe="Toes_{S}",
            shoulder="UpperArm_{S}",
            elbow="LowerArm_{S}",
            wrist="Hand_{S}",
        ),
        ("L", "R"),
        0.01,
        "Toes_{S}",
    ),  # fmt: skip
    "cmu_bvh": _bvh_rig(
        {k: v.replace("{P}", "") for k, v in MIXAMO.items()}, ("Left", "Right"), CMU, "{S}ToeBase"
    ),  # fmt: skip
    "mixamo7": _bvh_rig(
        {k: v.replace("{P}", "mixamorig7:") for k, v in MIXAMO.items()},
        ("Left", "Right"),
        0.01,
        "mixamorig7:{S}Toe_End",
    ),  # fmt: skip
    "biovision_cmu": _bvh_rig(
        dict(
            pelvis="Hips",
            neck="lowerneck",
            hip="{S}Hip",
            knee="{S}Knee",
            ankle="{S}Ankle",
            toe="{S}Toe",
            shoulder="{S}Shoulder",
            elbow="{S}Elbow",
            wrist="{S}Wrist",
        ),
        ("Left", "Right"),
        CMU,
        "{S}Toe",
    ),  # fmt: skip
    "daz": _bvh_rig(
        dict(
            pelvis="hip",
            neck="neck",
            hip="{S}Thigh",
            knee="{S}Shin",
            ankle="{S}Foot",
            shoulder="{S}Shldr",
            elbow="{S}ForeArm",
            wrist="{S}Hand",
        ),
        ("l", "r"),
        0.01,
        "{S}Foot",
    ),  # fmt: skip
    "mixamo_example": _bvh_rig(
        {k: v.replace("{P}", "") for k, v in MIXAMO.items()}, ("Left", "Right"), 0.0254, "{S}ToeBase"
    ),  # fmt: skip
    "cmu_asf": Rig(
        dict(
            pelvis=("a", "root"),
            neck=("a", "thorax"),
            hip=("a", "{S}hipjoint"),
            knee=("a", "{S}femur"),
            ankle=("a", "{S}tibia"),
            toe=("a", "{S}foot"),
            tip=("a", "{S}toes"),
            shoulder=("a", "{S}clavicle"),
            elbow=("a", "{S}humerus"),
            wrist=("a", "{S}radius"),
        ),
        ("l", "r"),
        CMU,
    ),  # fmt: skip
}
#: The rig family of each shared file (relative to its samples folder).
FAMILY = {
    "bn1_walk_normal_001.bvh": "bandai",
    "bn1_dance-short_normal_001.bvh": "bandai",
    "xia_neutral_01_000.bvh": "cmu_bvh",
    "cmu_12_01_walk.bvh": "cmu_bvh",
    "gan_Joe_Walk-In-Circle.bvh": "mixamo7",
    "ci_94_01.bvh": "biovision_cmu",
    "ci_05_20-daz.bvh": "daz",
    "bvh_example.bvh": "mixamo_example",
}


@dataclass(frozen=True)
class Points:
    """``{generic point: (F, 3) metres}``, Y up, of one motion on one rig; ``standing``: each foot point's
    height above its foot's lowest at rest (``clearance``, metres; 0 where the rest pose does not stand)."""

    at: dict[str, np.ndarray]
    clearance: dict[str, float]

    def __getitem__(self, key: str) -> np.ndarray:
        return self.at[key]

    def has(self, key: str) -> bool:
        return key in self.at


def _rot(axis: str, deg: np.ndarray) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    m = np.zeros(deg.shape + (3, 3))
    i, j = {"X": (1, 2), "Y": (2, 0), "Z": (0, 1)}[axis]
    k = 3 - i - j
    m[..., k, k] = 1.0
    m[..., i, i], m[..., i, j], m[..., j, i], m[..., j, j] = c, -s, s, c
    return m


def bvh_positions(text: str, frames: np.ndarray | None = None) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """``({joint: (F, 3)}, {joint: (F, 3) its first End Site})`` in file units, every frame or ``frames``."""
    joints, values, _ = parse(text)
    if frames is not None:
        values = values[frames]
    n = len(values)
    G: list[tuple[np.ndarray, np.ndarray]] = []
    pos: dict[str, np.ndarray] = {}
    ends: dict[str, np.ndarray] = {}
    k = 0
    for j in joints:
        t = np.broadcast_to(j.offset, (n, 3)).copy()
        R = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
        for ch in j.channels:
            v = values[:, k]
            k += 1
            if ch.endswith("position"):
                t[:, "XYZ".index(ch[0])] = v
            else:
                R = R @ _rot(ch[0], v)
        if j.parent >= 0:
            Rp, pp = G[j.parent]
            g = (Rp @ R, pp + np.einsum("fij,fj->fi", Rp, t))
        else:
            g = (R, t)
        G.append(g)
        pos[j.name] = g[1]
        if j.end_sites:
            ends[j.name] = g[1] + np.einsum("fij,j->fi", g[0], j.end_sites[0])
    return pos, ends


def bvh_rest_positions(text: str) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The all-zero pose's joints and End Sites (a one-frame motion of zeros), ``(1, 3)`` each."""
    head = text.partition("MOTION")[0]
    toks = head.split()
    width = sum(int(toks[i + 1]) for i, t in enumerate(toks) if t == "CHANNELS")
    zeros = " ".join(["0"] * width)
    return bvh_positions(head + f"MOTION\nFrames: 1\nFrame Time: 0.1\n{zeros}\n")


def _resolve(rig: Rig, key: str) -> list[tuple[str, str, str]]:
    """``[(generic name, kind, file name)]`` of a generic point (one per side for a side point)."""
    if key not in rig.points:
        return []
    kind, name = rig.points[key]
    if key in SIDE_POINTS:
        return [(f"{p}_{key}", kind, name.replace("{S}", s)) for p, s in zip("lr", rig.sides)]
    return [(key, kind, name)]


def points_from_bvh(rig: Rig, text: str, frames: np.ndarray | None = None) -> Points:
    """The generic points of a BVH motion on ``rig``, metres."""
    pos, ends = bvh_positions(text, frames)
    rest_pos, rest_ends = bvh_rest_positions(text)
    at, rest = {}, {}
    for key in rig.points:
        for gname, kind, name in _resolve(rig, key):
            src, src0 = (pos, rest_pos) if kind == "j" else (ends, rest_ends)
            at[gname] = src[name] * rig.metres
            rest[gname] = src0[name][0] * rig.metres
    return Points(at, _clearance(rest))


def points_from_asf(rig: Rig, skel, values: np.ndarray) -> Points:
    """The generic points of an ASF pose sequence (``(F, n_dofs)`` radians) on ``rig``, metres."""
    names = [(g, name) for key in rig.points for g, _, name in _resolve(rig, key)]
    at = {g: np.zeros((len(values), 3)) for g, _ in names}
    for f, row in enumerate(values):
        e = end_points(skel, row)
        for g, name in names:
            at[g][f] = e[name]
    e0 = end_points(skel, np.zeros(len(values[0])))
    rest = {g: np.array(e0[name]) * rig.metres for g, name in names}
    return Points({g: v * rig.metres for g, v in at.items()}, _clearance(rest))


FOOT = ("ankle", "toe", "tip")


def _clearance(rest: dict[str, np.ndarray]) -> dict[str, float]:
    """Each foot point's height above its foot's lowest point at rest, where the rest pose stands (the shin
    pointing down within 30 degrees); else 0."""
    out: dict[str, float] = {}
    for p in "lr":
        names = [f"{p}_{k}" for k in FOOT if f"{p}_{k}" in rest]
        shin = rest[f"{p}_ankle"] - rest[f"{p}_knee"]
        stands = shin[1] < -math.cos(math.radians(30.0)) * np.linalg.norm(shin)
        low = min(rest[n][1] for n in names)
        for n in names:
            out[n] = float(rest[n][1] - low) if stands else 0.0
    return out


def sole(points: Points, side: str) -> np.ndarray:
    """``(F,)`` the foot's sole height: the lowest of its points, each less its clearance at rest, metres."""
    names = [f"{side}_{k}" for k in FOOT if points.has(f"{side}_{k}")]
    return np.min([points[n][:, 1] - points.clearance[n] for n in names], axis=0)


def planted(points: Points, fps: float) -> dict[str, np.ndarray]:
    """``{side: (F,) bool}``: the sole within 5 cm of its floor (its 5th percentile) and the foot's slowest
    point under 0.3 m/s horizontally."""
    out = {}
    for side in "lr":
        h = sole(points, side)
        names = [f"{side}_{k}" for k in FOOT if points.has(f"{side}_{k}")]
        speed = np.min([np.linalg.norm(np.gradient(points[n][:, [0, 2]], axis=0), axis=1) * fps for n in names], axis=0)
        out[side] = (h - np.percentile(h, 5) < 0.05) & (speed < 0.3)
    return out


def slide_mm(points: Points, masks: dict[str, np.ndarray]) -> float:
    """Horizontal travel per planted frame of each foot's least-moving point, over ``masks``, mm."""
    travel, count = 0.0, 0
    for side, m in masks.items():
        names = [f"{side}_{k}" for k in FOOT if points.has(f"{side}_{k}")]
        step = np.min([np.linalg.norm(np.diff(points[n][:, [0, 2]], axis=0), axis=1) for n in names], axis=0)
        both = m[1:] & m[:-1]
        travel += float(step[both].sum())
        count += int(m.sum())
    return 1000.0 * travel / count if count else 0.0


def leg_m(points: Points) -> float:
    """Mean thigh plus shin length, metres (first frame)."""
    out = []
    for p in "lr":
        out.append(
            np.linalg.norm(points[f"{p}_knee"][0] - points[f"{p}_hip"][0])
            + np.linalg.norm(points[f"{p}_ankle"][0] - points[f"{p}_knee"][0])
        )
    return float(np.mean(out))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def p95_deg(a: np.ndarray, b: np.ndarray) -> float:
    cos = np.clip(np.einsum("fi,fi->f", _unit(a), _unit(b)), -1.0, 1.0)
    return float(np.degrees(np.percentile(np.arccos(cos), 95)))


SEGMENTS = {
    "arms": [(f"{p}_shoulder", f"{p}_elbow") for p in "lr"] + [(f"{p}_elbow", f"{p}_wrist") for p in "lr"],
    "legs": [(f"{p}_hip", f"{p}_knee") for p in "lr"] + [(f"{p}_knee", f"{p}_ankle") for p in "lr"],
    "spine": [("pelvis", "neck")],
    "pelvis_line": [("l_hip", "r_hip")],
    "shoulder_line": [("l_shoulder", "r_shoulder")],
}


@dataclass(frozen=True)
class Scores:
    """The issue's numbers for one retarget (angles in degrees, heights in metres, slide in mm per frame)."""

    arms: float
    legs: float
    spine: float
    pelvis_line: float
    shoulder_line: float
    slide_source_mm: float
    slide_target_mm: float
    sole_source_m: float
    sole_target_m: float
    sink_m: float
    source_sink_m: float
    below_source_m: float
    path_m: float
    path_gap_m: float
    frames_source: int
    frames_target: int

    def failures(self) -> list[str]:
        """The done-when targets this retarget misses."""
        out = []
        for name, limit in (("arms", 3.0), ("legs", 6.0), ("spine", 8.0), ("pelvis_line", 8.0),
                            ("shoulder_line", 8.0)):  # fmt: skip
            if not getattr(self, name) <= limit:
                out.append(f"{name} {getattr(self, name):.1f} > {limit}")
        if not self.slide_target_mm <= 0.5 * self.slide_source_mm:
            out.append(f"slide {self.slide_target_mm:.2f} > half of {self.slide_source_mm:.2f} mm")
        if not abs(self.sole_target_m - self.sole_source_m) <= 0.02:
            out.append(f"sole {self.sole_target_m * 100:.1f} vs {self.sole_source_m * 100:.1f} cm")
        if not self.sink_m >= min(self.source_sink_m, 0.0) - 0.02:
            out.append(
                f"a planted sole {self.sink_m * 100:.1f} cm below the floor (the source's own lowest: "
                f"{self.source_sink_m * 100:.1f})"
            )
        if not self.below_source_m >= -0.02:
            out.append(f"a sole {self.below_source_m * 100:.1f} cm below the source's lowest")
        if not self.path_gap_m <= max(0.1 * self.path_m, 0.05):
            out.append(f"root path gap {self.path_gap_m:.3f} m of {self.path_m:.3f} m")
        if self.frames_source != self.frames_target:
            out.append(f"frames {self.frames_target} of {self.frames_source}")
        return out


def measure(src: Points, tgt: Points, fps: float) -> Scores:
    """The :class:`Scores` of a retarget, ``src`` and ``tgt`` over the same frames."""
    angles = {k: max(p95_deg(src[b] - src[a], tgt[b] - tgt[a]) for a, b in segs) for k, segs in SEGMENTS.items()}
    masks = planted(src, fps)
    sole_s = np.concatenate([sole(src, p)[masks[p]] for p in "lr"])
    sole_t = np.concatenate([sole(tgt, p)[masks[p]] for p in "lr"])
    ratio = leg_m(tgt) / leg_m(src)
    ps, pt = src["pelvis"][:, [0, 2]] * ratio, tgt["pelvis"][:, [0, 2]]
    gap = (pt - pt[0]) - (ps - ps[0])
    return Scores(
        arms=angles["arms"],
        legs=angles["legs"],
        spine=angles["spine"],
        pelvis_line=angles["pelvis_line"],
        shoulder_line=angles["shoulder_line"],
        slide_source_mm=slide_mm(src, masks),
        slide_target_mm=slide_mm(tgt, masks),
        sole_source_m=float(np.median(sole_s)) if len(sole_s) else 0.0,
        sole_target_m=float(np.median(sole_t)) if len(sole_t) else 0.0,
        sink_m=float(sole_t.min() - np.median(sole_s)) if len(sole_t) else 0.0,
        source_sink_m=float(sole_s.min() - np.median(sole_s)) if len(sole_s) else 0.0,
        below_source_m=float(min(sole(tgt, p).min() for p in "lr") - min(sole(src, p).min() for p in "lr")),
        path_m=float(np.linalg.norm(np.diff(ps, axis=0), axis=1).sum()),
        path_gap_m=float(np.linalg.norm(gap, axis=1).max()),
        frames_source=len(src["pelvis"]),
        frames_target=len(tgt["pelvis"]),
    )


def family_of(path: Path | str) -> Rig:
    return RIGS[FAMILY[Path(path).name]]


#: glTF characters (of ../shared/characters): each generic point's node name, written from the files by
#: hand (``l_``/``r_`` sides spelled out: CesiumMan's arms are ``..._L__4_`` and ``..._R``). Metres.
CHARACTERS: dict[str, dict[str, str]] = {
    "CesiumMan.glb": {
        "pelvis": "Skeleton_torso_joint_1", "neck": "Skeleton_neck_joint_1",
        "l_hip": "leg_joint_L_1", "l_knee": "leg_joint_L_2", "l_ankle": "leg_joint_L_3", "l_tip": "leg_joint_L_5",
        "r_hip": "leg_joint_R_1", "r_knee": "leg_joint_R_2", "r_ankle": "leg_joint_R_3", "r_tip": "leg_joint_R_5",
        "l_shoulder": "Skeleton_arm_joint_L__4_", "l_elbow": "Skeleton_arm_joint_L__3_",
        "l_wrist": "Skeleton_arm_joint_L__2_",
        "r_shoulder": "Skeleton_arm_joint_R", "r_elbow": "Skeleton_arm_joint_R__2_",
        "r_wrist": "Skeleton_arm_joint_R__3_",
    },
    "KayKit_Mannequin/manny_med_mod.gltf": {
        "pelvis": "hips", "neck": "head",
        **{f"{p}_{k}": f"{v}.{p}" for p in "lr" for k, v in (
            ("hip", "upperleg"), ("knee", "lowerleg"), ("ankle", "foot"), ("tip", "toes"),
            ("shoulder", "upperarm"), ("elbow", "lowerarm"), ("wrist", "wrist"))},
    },
    "VRoid_AnimeBoy/scene.gltf": {
        "pelvis": "J_Bip_C_Hips_110", "neck": "J_Bip_C_Neck_60",
        "l_hip": "J_Bip_L_UpperLeg_105", "l_knee": "J_Bip_L_LowerLeg_104", "l_ankle": "J_Bip_L_Foot_103",
        "l_tip": "J_Bip_L_ToeBase_102", "r_hip": "J_Bip_R_UpperLeg_109", "r_knee": "J_Bip_R_LowerLeg_108",
        "r_ankle": "J_Bip_R_Foot_107", "r_tip": "J_Bip_R_ToeBase_106",
        "l_shoulder": "J_Bip_L_UpperArm_78", "l_elbow": "J_Bip_L_LowerArm_77", "l_wrist": "J_Bip_L_Hand_76",
        "r_shoulder": "J_Bip_R_UpperArm_97", "r_elbow": "J_Bip_R_LowerArm_96", "r_wrist": "J_Bip_R_Hand_95",
    },
}  # fmt: skip


def points_from_gltf(table: dict[str, str], path: Path, animation: int) -> Points:
    """The generic points of a glTF animation (one key a frame, every channel keyed alike or held by one
    key) by :mod:`gltf_reference`'s node composition, metres."""
    from gltf_reference import animated, local_matrix, read

    g = read(path)
    nodes = g.doc["nodes"]
    index = {n.get("name"): i for i, n in enumerate(nodes)}
    parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
    channels = animated(g, animation)
    frames = max(len(v) for (_, v, _) in channels.values())

    def world(i: int, key: int | None, memo: dict[int, np.ndarray]) -> np.ndarray:
        if i not in memo:
            over = {}
            if key is not None:
                over = {p: v[min(key, len(v) - 1)] for (n, p), (_, v, _) in channels.items() if n == i}
            m = local_matrix(nodes[i], over, unit=True)
            memo[i] = world(parent[i], key, memo) @ m if i in parent else m
        return memo[i]

    at = {k: np.zeros((frames, 3)) for k in table}
    for f in range(frames):
        memo: dict[int, np.ndarray] = {}
        for k, name in table.items():
            at[k][f] = world(index[name], f, memo)[:3, 3]
    memo = {}
    rest = {k: world(index[name], None, memo)[:3, 3] for k, name in table.items()}
    return Points(at, _clearance(rest))
