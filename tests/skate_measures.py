"""Foot-skate measures written for the tests and the benchmark alone (issues #14 and #25), so the
cleanup is judged by a detector and numbers that share nothing with ``ik_viewer.edit``.

* A rig's legs are named here (:class:`Legs`: thigh, shin, foot and toes per side, the toes None on a
  rig without them); its metres per unit come from its legs' rest length (:func:`metres_of`).
* A foot point (the ball and the toe tip of each foot: the ends of the foot and toes bones; on a rig
  without toes the ankle and the foot's end) is *planted* when it is within 5 cm of its own
  5th-percentile height and moves slower than 0.5 m/s horizontally (central differences). The
  detector runs on the original motion.
* The *slide* is the horizontal travel between consecutive planted frames; the *step slide*
  (:func:`step_slide_m`) counts, in each step of a foot (a run of frames in which any of its points is
  planted), only its least-moving planted point, so that a toe rolling on a planted ball is not slide.
* The *acceleration* is a percentile of |second difference| of every joint's position.
* A knee's *flex* is the angle between the thigh's and the shin's directions; a *turn* of a foot or
  toe segment the angle between its direction before and after.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ik_viewer import Motion, Skeleton, forward_kinematics

HEIGHT_M = 0.05
SPEED_M_S = 0.5
BENT_DEG = 3.0
#: The thigh plus the shin of an adult, metres: a rig's size for :func:`metres_of`.
LEG_M = 0.85


@dataclass(frozen=True)
class Legs:
    """Bone names of one rig's legs: ``(thigh, shin, foot, toes)`` per side (toes None: no toe joint)."""

    left: tuple[str, str, str, str | None]
    right: tuple[str, str, str, str | None]

    @property
    def bones(self) -> tuple[str, ...]:
        return tuple(b for b in self.left + self.right if b is not None)

    def points(self) -> list[str]:
        """The bones whose ends are the foot points: foot and toes, or shin and foot without toes."""
        return [b for side in (self.left, self.right) for b in foot_points(side)]


def foot_points(side: tuple[str, str, str, str | None]) -> list[str]:
    """One side's point bones (the ball first)."""
    return [side[2], side[3]] if side[3] is not None else [side[2], side[1]]


CMU_LEGS = Legs(("lfemur", "ltibia", "lfoot", "ltoes"), ("rfemur", "rtibia", "rfoot", "rtoes"))
MOTIONBUILDER_LEGS = Legs(
    ("LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"), ("RightUpLeg", "RightLeg", "RightFoot", "RightToeBase")
)
MIXAMO7_LEGS = Legs(
    tuple(f"mixamorig7:{b}" for b in MOTIONBUILDER_LEGS.left),  # type: ignore[arg-type]
    tuple(f"mixamorig7:{b}" for b in MOTIONBUILDER_LEGS.right),  # type: ignore[arg-type]
)
BANDAI_LEGS = Legs(("UpperLeg_L", "LowerLeg_L", "Foot_L", "Toes_L"), ("UpperLeg_R", "LowerLeg_R", "Foot_R", "Toes_R"))
BIOVISION_LEGS = Legs(
    ("LeftHip", "LeftKnee", "LeftAnkle", "LeftToe"), ("RightHip", "RightKnee", "RightAnkle", "RightToe")
)
DAZ_LEGS = Legs(("lThigh", "lShin", "lFoot", None), ("rThigh", "rShin", "rFoot", None))


def metres_of(skel: Skeleton, legs: Legs) -> float:
    """Metres per file unit: :data:`LEG_M` over the mean rest length of thigh plus shin (hip to ankle)."""
    rest = forward_kinematics(skel, skel.rest_pose())
    lengths = []
    for side in (legs.left, legs.right):
        hip = rest[skel.bones[skel.index(side[0])].parent]
        lengths.append(np.linalg.norm(rest[skel.index(side[1])] - hip))
    return LEG_M / float(np.mean(lengths))


def end_points(skel: Skeleton, motion: Motion) -> np.ndarray:
    """``(F, n_bones, 3)`` every bone's end point (a joint), file units."""
    return forward_kinematics(skel, motion)


def planted(ends: np.ndarray, skel: Skeleton, legs: Legs, metres: float, fps: float) -> dict[str, np.ndarray]:
    """``{bone: (F,) bool}`` of the foot points (ends of :meth:`Legs.points`), Y up."""
    out = {}
    for bone in legs.points():
        p = ends[:, skel.index(bone)] * metres
        y = p[:, 1]
        xz = p[:, [0, 2]]
        v = np.linalg.norm(np.gradient(xz, axis=0), axis=1) * fps
        out[bone] = (y - np.percentile(y, 5.0) < HEIGHT_M) & (v < SPEED_M_S)
    return out


def slide_m(ends: np.ndarray, skel: Skeleton, masks: dict[str, np.ndarray], metres: float) -> float:
    """Summed horizontal travel of each point between its consecutive planted frames, metres."""
    total = 0.0
    for bone, mask in masks.items():
        xz = ends[:, skel.index(bone)][:, [0, 2]] * metres
        step = np.linalg.norm(np.diff(xz, axis=0), axis=1)
        total += float(step[mask[1:] & mask[:-1]].sum())
    return total


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2])]


def step_slide_m(ends: np.ndarray, skel: Skeleton, legs: Legs, masks: dict[str, np.ndarray], metres: float) -> float:
    """Summed over every step of every foot: the step's frames times the travel per planted frame pair of
    the point that moved least in it (of those planted in it for 2 frames or more), metres."""
    total = 0.0
    for side in (legs.left, legs.right):
        names = foot_points(side)
        step_mask = np.any([masks[b] for b in names], axis=0)
        for first, last in _runs(step_mask):
            rates = []
            for b in names:
                m = masks[b][first : last + 1]
                pairs = m[1:] & m[:-1]
                if pairs.sum() == 0:
                    continue
                xz = ends[first : last + 1, skel.index(b)][:, [0, 2]] * metres
                travel = np.linalg.norm(np.diff(xz, axis=0), axis=1)[pairs].sum()
                rates.append(travel / pairs.sum())
            if rates:
                total += min(rates) * (last - first)
    return total


def acceleration(ends: np.ndarray, metres: float, fps: float, q: float, bones: list[int] | None = None) -> float:
    """The ``q``-th percentile of |second difference| of the joints' positions (all, or ``bones``), m/s²."""
    p = ends if bones is None else ends[:, bones]
    a = np.linalg.norm(np.diff(p * metres, n=2, axis=0), axis=2) * fps * fps
    return float(np.percentile(a, q))


def upper_body(skel: Skeleton, legs: Legs) -> list[int]:
    """Bones that are neither a leg bone nor below one (the root is the upper body's: it carries it)."""
    leg = {skel.index(b) for b in legs.bones}
    return [i for i in range(len(skel.bones)) if not leg.intersection(skel.ancestors(i))]


def leg_bones(skel: Skeleton, legs: Legs) -> list[int]:
    """The leg bones and every bone below them."""
    up = set(upper_body(skel, legs))
    return [i for i in range(len(skel.bones)) if i not in up]


def knee_deg(ends: np.ndarray, skel: Skeleton, thigh: str, shin: str) -> np.ndarray:
    """``(F,)`` the angle between the thigh's and the shin's directions, degrees."""
    t, s = skel.index(thigh), skel.index(shin)
    hip = ends[:, skel.bones[t].parent]
    knee, ankle = ends[:, t], ends[:, s]
    return _angle_deg(knee - hip, ankle - knee)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cos = np.einsum("fi,fi->f", a, b) / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def segment_turns_deg(e0: np.ndarray, e1: np.ndarray, skel: Skeleton, legs: Legs) -> np.ndarray:
    """``(F, n)`` the turn of each foot and toe segment (its start to its end: ankle to ball, ball to toe
    tip) from before (``e0``) to after (``e1``), degrees; a segment of no length (a toe whose End Site
    sits on its joint) has no direction and is left out."""
    out = []
    for side in (legs.left, legs.right):
        for bone in side[2:]:
            if bone is None:
                continue
            b = skel.index(bone)
            p = skel.bones[b].parent
            if np.linalg.norm(e0[:, b] - e0[:, p], axis=1).min() < 1e-9:
                continue
            out.append(_angle_deg(e0[:, b] - e0[:, p], e1[:, b] - e1[:, p]))
    return np.stack(out, axis=1)


@dataclass(frozen=True)
class Scores:
    cut: float  # fraction of the planted slide removed
    acc99: float  # p99 acceleration, after / before
    acc999: float  # p99.9, after / before
    upper99: float  # the upper body's p99, after / before
    straightened: float  # fraction of frames where a bent knee came out straight
    slide_before_m: float
    slide_after_m: float
    step_cut: float = 1.0  # fraction of the step slide (least-moving point) removed
    legs99: float = 1.0  # the legs' p99, after / before
    bent_straight: float = 0.0  # fraction of frames where a knee bent >= 10 deg came out < 3 deg
    bend_lost: float = 0.0  # fraction of frames where a knee lost more than 10 deg of flex
    turn95_deg: float = 0.0  # foot and toe segment turn, p95 over the frames where it turned at all
    turn95_all_deg: float = 0.0  # the same over every frame
    turn_max_deg: float = 0.0
    new_penetration_m: float = 0.0  # how much further below the input's lowest foot point any point went
    upper_moved_m: float = 0.0  # the largest move of an upper-body joint (the root included)
    step_slide_before_m: float = 0.0
    step_slide_after_m: float = 0.0


def score(skel: Skeleton, before: Motion, after: Motion, legs: Legs, metres: float, fps: float) -> Scores:
    """The issues' measures of a cleanup ``before`` → ``after``."""
    e0, e1 = end_points(skel, before), end_points(skel, after)
    masks = planted(e0, skel, legs, metres, fps)
    s0, s1 = slide_m(e0, skel, masks, metres), slide_m(e1, skel, masks, metres)
    t0, t1 = step_slide_m(e0, skel, legs, masks, metres), step_slide_m(e1, skel, legs, masks, metres)
    up = upper_body(skel, legs)
    straight = np.zeros(len(before), dtype=bool)
    bent_straight = np.zeros(len(before), dtype=bool)
    lost = np.zeros(len(before), dtype=bool)
    for side in (legs.left, legs.right):
        k0, k1 = knee_deg(e0, skel, side[0], side[1]), knee_deg(e1, skel, side[0], side[1])
        straight |= (k0 >= BENT_DEG) & (k1 < BENT_DEG)
        bent_straight |= (k0 >= 10.0) & (k1 < 3.0)
        lost |= k0 - k1 > 10.0
    turns = segment_turns_deg(e0, e1, skel, legs)
    turned = turns[turns > 1e-6]
    pts = [skel.index(b) for b in legs.points()]
    floor = e0[:, pts, 1].min()
    low0, low1 = e0[:, pts, 1].min(axis=1), e1[:, pts, 1].min(axis=1)
    below = np.maximum(floor - low1, 0.0) - np.maximum(floor - low0, 0.0)
    return Scores(
        cut=1.0 - s1 / s0 if s0 > 0 else 1.0,
        acc99=acceleration(e1, metres, fps, 99) / acceleration(e0, metres, fps, 99),
        acc999=acceleration(e1, metres, fps, 99.9) / acceleration(e0, metres, fps, 99.9),
        upper99=acceleration(e1, metres, fps, 99, up) / acceleration(e0, metres, fps, 99, up),
        straightened=float(straight.mean()),
        slide_before_m=s0,
        slide_after_m=s1,
        step_cut=1.0 - t1 / t0 if t0 > 0 else 1.0,
        legs99=acceleration(e1, metres, fps, 99, leg_bones(skel, legs))
        / acceleration(e0, metres, fps, 99, leg_bones(skel, legs)),
        bent_straight=float(bent_straight.mean()),
        bend_lost=float(lost.mean()),
        turn95_deg=float(np.percentile(turned, 95)) if turned.size else 0.0,
        turn95_all_deg=float(np.percentile(turns, 95)),
        turn_max_deg=float(turns.max()),
        new_penetration_m=float(below.max()) * metres,
        upper_moved_m=float(np.linalg.norm(e1[:, up] - e0[:, up], axis=2).max()) * metres,
        step_slide_before_m=t0,
        step_slide_after_m=t1,
    )
