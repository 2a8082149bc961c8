"""Foot-skate measures written for the tests and the benchmark alone (issue #14's definitions), so the
cleanup is judged by a detector and numbers that share nothing with ``ik_viewer.edit``.

* A foot point (the ball and the toe tip of each foot: the ends of the foot and toes bones) is
  *planted* when it is within 5 cm of its own 5th-percentile height and moves slower than 0.5 m/s
  horizontally (central differences). The detector runs on the original motion.
* The *slide* is the horizontal travel between consecutive planted frames.
* The *acceleration* is a percentile of |second difference| of every joint's position.
* A knee is *bent* at 3° or more between the thigh's and the shin's directions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ik_viewer import Motion, Skeleton, forward_kinematics

HEIGHT_M = 0.05
SPEED_M_S = 0.5
BENT_DEG = 3.0


@dataclass(frozen=True)
class Legs:
    """Bone names of one rig's legs: ``(thigh, shin, foot, toes)`` per side."""

    left: tuple[str, str, str, str]
    right: tuple[str, str, str, str]

    @property
    def bones(self) -> tuple[str, ...]:
        return self.left + self.right


CMU_LEGS = Legs(("lfemur", "ltibia", "lfoot", "ltoes"), ("rfemur", "rtibia", "rfoot", "rtoes"))
MOTIONBUILDER_LEGS = Legs(
    ("LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"), ("RightUpLeg", "RightLeg", "RightFoot", "RightToeBase")
)


def end_points(skel: Skeleton, motion: Motion) -> np.ndarray:
    """``(F, n_bones, 3)`` every bone's end point (a joint), file units."""
    return forward_kinematics(skel, motion)


def planted(ends: np.ndarray, skel: Skeleton, legs: Legs, metres: float, fps: float) -> dict[str, np.ndarray]:
    """``{bone: (F,) bool}`` of the balls and toe tips (ends of the foot and toes bones), Y up."""
    out = {}
    for side in (legs.left, legs.right):
        for bone in side[2:]:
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


def acceleration(ends: np.ndarray, metres: float, fps: float, q: float, bones: list[int] | None = None) -> float:
    """The ``q``-th percentile of |second difference| of the joints' positions (all, or ``bones``), m/s²."""
    p = ends if bones is None else ends[:, bones]
    a = np.linalg.norm(np.diff(p * metres, n=2, axis=0), axis=2) * fps * fps
    return float(np.percentile(a, q))


def upper_body(skel: Skeleton, legs: Legs) -> list[int]:
    """Bones that are neither a leg bone nor below one (the root is the upper body's: it carries it)."""
    leg = {skel.index(b) for b in legs.bones}
    return [i for i in range(len(skel.bones)) if not leg.intersection(skel.ancestors(i))]


def knee_deg(ends: np.ndarray, skel: Skeleton, thigh: str, shin: str) -> np.ndarray:
    """``(F,)`` the angle between the thigh's and the shin's directions, degrees."""
    t, s = skel.index(thigh), skel.index(shin)
    hip = ends[:, skel.bones[t].parent]
    knee, ankle = ends[:, t], ends[:, s]
    a, b = knee - hip, ankle - knee
    cos = np.einsum("fi,fi->f", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


@dataclass(frozen=True)
class Scores:
    cut: float  # fraction of the planted slide removed
    acc99: float  # p99 acceleration, after / before
    acc999: float  # p99.9, after / before
    upper99: float  # the upper body's p99, after / before
    straightened: float  # fraction of frames where a bent knee came out straight
    slide_before_m: float
    slide_after_m: float


def score(skel: Skeleton, before: Motion, after: Motion, legs: Legs, metres: float, fps: float) -> Scores:
    """The issue's measures of a cleanup ``before`` → ``after``."""
    e0, e1 = end_points(skel, before), end_points(skel, after)
    masks = planted(e0, skel, legs, metres, fps)
    s0, s1 = slide_m(e0, skel, masks, metres), slide_m(e1, skel, masks, metres)
    up = upper_body(skel, legs)
    straight = np.zeros(len(before), dtype=bool)
    for side in (legs.left, legs.right):
        k0, k1 = knee_deg(e0, skel, side[0], side[1]), knee_deg(e1, skel, side[0], side[1])
        straight |= (k0 >= BENT_DEG) & (k1 < BENT_DEG)
    return Scores(
        cut=1.0 - s1 / s0 if s0 > 0 else 1.0,
        acc99=acceleration(e1, metres, fps, 99) / acceleration(e0, metres, fps, 99),
        acc999=acceleration(e1, metres, fps, 99.9) / acceleration(e0, metres, fps, 99.9),
        upper99=acceleration(e1, metres, fps, 99, up) / acceleration(e0, metres, fps, 99, up),
        straightened=float(straight.mean()),
        slide_before_m=s0,
        slide_after_m=s1,
    )
