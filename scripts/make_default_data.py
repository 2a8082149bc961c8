"""Write the bundled humanoid skeleton, walk and skating walk (data/asf_amc/humanoid*.asf/amc).

The skeleton uses the CMU bone names and hierarchy with this project's own
proportions (a 1.75 m adult) and joint limits, in CMU-style units
(``length 0.45``: one unit is 0.0254 / 0.45 m). The walk is 3 s at 120 fps,
one gait cycle (two steps) a second at 1.3 m/s. The root, the spine and the
arms are sinusoids; the legs plant their feet as a walk does: each foot lands
flat and stays put on the ground for :data:`STANCE` of the cycle (60 %: both
feet down around each step), its heel rising about the planted ball and toes
before toe-off, and swings forward in an arc for the rest; the hip, knee, ankle
and toe angles are solved by this project's IK for the ankle, the ball and the
toes' tip (a pole keeps the knee forward). ``humanoid_skate.amc`` is the same joint angles
with the root moving 10 % too fast (``SKATE_SPEEDUP``), so each planted foot
slides back about 8 cm a step: the clip to try the foot-skate cleanup on.

    python scripts/make_default_data.py [OUTPUT_DIR]
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

M_PER_UNIT = 0.0254 / 0.45
FPS = 120
SECONDS = 3.0
STRIDE_HZ = 1.0  # one full gait cycle (two steps) per second
SKATE_SPEEDUP = 1.1  # humanoid_skate.amc: the root moves this much too fast
SPEED_M_S = 1.3  # forward along +z
STANCE = 0.6  # the share of a gait cycle a foot is planted
LIFT_M = 0.07  # how high the ankle rises mid-swing
BOB_M = 0.025  # the pelvis: lowest when both feet are down, highest mid-stance
REACH = 0.995  # the longest hip-to-ankle distance of a step, as a share of the leg's length
FOOT_X_M = 0.11  # each foot's path this far to the side of the body's centre line
PLANT_AHEAD = 0.25  # the share of a stride the foot lands ahead of the hip (it leaves STANCE - this behind)
HEEL_OFF = 0.4  # the share of a cycle after which the heel of the planted foot rises (the ball stays)
PITCH_DEG = 30.0  # the foot's pitch at toe-off
_INF = ("-inf", "inf")


def _bone(name, direction, length_m, axis=(0.0, 0.0, 0.0), dofs=(), limits=()):
    return {
        "name": name,
        "direction": direction,
        "length": length_m / M_PER_UNIT,
        "axis": axis,
        "dofs": dofs,
        "limits": limits,
    }


def _side(s: str, sign: float) -> list[dict]:
    """Leg and arm bones of one side; sign is +1 for the left (+x), -1 for the right."""
    tilt = math.radians(17.5)
    leg = (sign * math.sin(tilt), -math.cos(tilt), 0.0)
    a = 17.5 * sign
    return [
        _bone(f"{s}hipjoint", (sign * 0.55, -0.78, 0.22), 0.105),
        _bone(
            f"{s}femur",
            leg,
            0.43,
            (0, 0, a),
            ("rx", "ry", "rz"),
            ((-150, 25), (-65, 65), (-55, 65) if sign > 0 else (-65, 55)),
        ),
        _bone(f"{s}tibia", leg, 0.44, (0, 0, a), ("rx",), ((-5, 165),)),
        _bone(
            f"{s}foot",
            (sign * 0.08, -0.24, 0.97),
            0.14,
            (-90, 0, a),
            ("rx", "rz"),
            ((-40, 85), (-65, 20) if sign > 0 else (-20, 65)),
        ),
        _bone(f"{s}toes", (0.0, 0.0, 1.0), 0.065, (-90, 0, a), ("rx",), ((-85, 35),)),
        _bone(
            f"{s}clavicle",
            (sign * 0.94, 0.34, 0.0),
            0.17,
            (0, 0, 0),
            ("ry", "rz"),
            ((-25, 25), (-15, 25) if sign > 0 else (-25, 15)),
        ),
        _bone(
            f"{s}humerus",
            (sign * 1.0, 0.0, 0.0),
            0.29,
            (0, 0, 90 * sign),
            ("rx", "ry", "rz"),
            ((-60, 170), (-70, 70) if sign > 0 else (-70, 70), (-100, 60) if sign > 0 else (-60, 100)),
        ),
        _bone(f"{s}radius", (sign * 1.0, 0.0, 0.0), 0.25, (0, 0, 90 * sign), ("rx",), ((-5, 165),)),
        _bone(f"{s}wrist", (sign * 1.0, 0.0, 0.0), 0.05, (0, 0, 90 * sign), ("ry",), ((-85, 85),)),
        _bone(
            f"{s}hand",
            (sign * 1.0, 0.0, 0.0),
            0.08,
            (0, 0, 90 * sign),
            ("rx", "rz"),
            ((-80, 80), (-25, 35) if sign > 0 else (-35, 25)),
        ),
        _bone(f"{s}fingers", (sign * 1.0, 0.0, 0.0), 0.07, (0, 0, 90 * sign), ("rx",), ((0, 100),)),
        _bone(f"{s}thumb", (sign * 0.71, 0.0, 0.71), 0.05, (0, 0, 90 * sign), ("rx", "rz"), ((-45, 45), (-45, 45))),
    ]


def bones() -> list[dict]:
    """All bones, in the order the ASF lists them."""
    left, right = _side("l", 1.0), _side("r", -1.0)
    spine = [
        _bone("lowerback", (0.0, 1.0, -0.05), 0.12, dofs=("rx", "ry", "rz"), limits=((-25, 40), (-30, 30), (-25, 25))),
        _bone("upperback", (0.0, 1.0, 0.02), 0.12, dofs=("rx", "ry", "rz"), limits=((-25, 40), (-30, 30), (-25, 25))),
        _bone("thorax", (0.0, 1.0, 0.04), 0.12, dofs=("rx", "ry", "rz"), limits=((-20, 35), (-25, 25), (-20, 20))),
        _bone("lowerneck", (0.0, 1.0, 0.1), 0.085, dofs=("rx", "ry", "rz"), limits=((-40, 45), (-45, 45), (-35, 35))),
        _bone("upperneck", (0.0, 1.0, 0.05), 0.085, dofs=("rx", "ry", "rz"), limits=((-40, 45), (-45, 45), (-35, 35))),
        _bone("head", (0.0, 1.0, 0.08), 0.10, dofs=("rx", "ry", "rz"), limits=((-40, 45), (-45, 45), (-35, 35))),
    ]
    return left[:5] + right[:5] + spine + left[5:] + right[5:]


HIERARCHY = [
    "root lhipjoint rhipjoint lowerback",
    "lhipjoint lfemur",
    "lfemur ltibia",
    "ltibia lfoot",
    "lfoot ltoes",
    "rhipjoint rfemur",
    "rfemur rtibia",
    "rtibia rfoot",
    "rfoot rtoes",
    "lowerback upperback",
    "upperback thorax",
    "thorax lowerneck lclavicle rclavicle",
    "lowerneck upperneck",
    "upperneck head",
    "lclavicle lhumerus",
    "lhumerus lradius",
    "lradius lwrist",
    "lwrist lhand",
    "lhand lfingers lthumb",
    "rclavicle rhumerus",
    "rhumerus rradius",
    "rradius rwrist",
    "rwrist rhand",
    "rhand rfingers rthumb",
]


def _num(x: float) -> str:
    return f"{x:.6g}"


def asf_text() -> str:
    out = [
        "# Humanoid skeleton written by ik-viewer's scripts/make_default_data.py",
        ":version 1.10",
        ":name ik-viewer-humanoid",
        ":units",
        "  mass 1.0",
        "  length 0.45",
        "  angle deg",
        ":documentation",
        "  CMU bone names and hierarchy; proportions of a 1.75 m adult.",
        "  One length unit is 0.0254 / 0.45 m.",
        ":root",
        "  order TX TY TZ RX RY RZ",
        "  axis XYZ",
        "  position 0 0 0",
        "  orientation 0 0 0",
        ":bonedata",
    ]
    for i, b in enumerate(bones(), start=1):
        norm = math.sqrt(sum(c * c for c in b["direction"]))
        out += [
            "  begin",
            f"    id {i}",
            f"    name {b['name']}",
            "    direction " + " ".join(_num(c / norm) for c in b["direction"]),
            f"    length {_num(b['length'])}",
            "    axis " + " ".join(_num(c) for c in b["axis"]) + " XYZ",
        ]
        if b["dofs"]:
            out.append("    dof " + " ".join(b["dofs"]))
            pairs = [f"({_num(lo)} {_num(hi)})" for lo, hi in b["limits"]]
            out.append("    limits " + pairs[0])
            out += ["           " + p for p in pairs[1:]]
        out.append("  end")
    out += [":hierarchy", "  begin"] + ["    " + h for h in HIERARCHY] + ["  end"]
    return "\n".join(out) + "\n"


def _upper_frame(t: float, hip_height: float) -> dict[str, list[float]]:
    """Bone values (degrees, file units) at time t seconds of everything but the legs
    (those are solved, :func:`walk`); the legs straight."""
    w = 2 * math.pi * STRIDE_HZ * t
    s, c = math.sin(w), math.cos(w)
    speed = SPEED_M_S / M_PER_UNIT
    bob = -BOB_M / M_PER_UNIT * math.cos(2 * w)  # low at each heel strike (t = 0, 0.5 s, ...)
    f = {
        "root": [0.0, hip_height + bob, speed * t, 2.0, 4.0 * s, 2.0 * c],
        "lowerback": [4.0, -3.0 * s, 1.0 * c],
        "upperback": [2.0, -3.0 * s, 0.0],
        "thorax": [1.0, -2.0 * s, 0.0],
        "lowerneck": [-3.0, 2.0 * s, 0.0],
        "upperneck": [-2.0, 2.0 * s, 0.0],
        "head": [2.0, 1.0 * s, 0.0],
    }
    for side, phase in (("l", 0.0), ("r", math.pi)):
        sp = math.sin(w + phase + math.pi / 2)  # the arm swings with the other side's leg
        mirror = 1.0 if side == "l" else -1.0
        f[f"{side}femur"] = [0.0, 0.0, 0.0]
        f[f"{side}tibia"] = [5.0]
        f[f"{side}foot"] = [0.0, 0.0]
        f[f"{side}toes"] = [0.0]
        f[f"{side}clavicle"] = [0.0, 0.0]
        f[f"{side}humerus"] = [25.0 * sp, 0.0, -70.0 * mirror]
        f[f"{side}radius"] = [25.0 + 15.0 * max(0.0, sp)]
        f[f"{side}wrist"] = [0.0]
        f[f"{side}hand"] = [0.0, 0.0]
        f[f"{side}fingers"] = [10.0]
        f[f"{side}thumb"] = [0.0, 0.0]
    return f


def foot_targets(t: float, side_phase: float) -> tuple[float, float, float, float]:
    """Where a foot is at ``t`` seconds: the ball's forward position and lift (metres), the foot's
    pitch (radians, heel up) and how far the toes have turned with it (0 flat on the ground, 1 with
    the foot).

    The foot is put down flat at the start of each of its cycles (``side_phase`` of a cycle late:
    0 left, 0.5 right), half of :data:`STANCE` of a stride ahead of the hip, and stays there while
    the hip passes over it; from :data:`HEEL_OFF` of the cycle the heel rises about the planted
    ball and toes (to :data:`PITCH_DEG` at toe-off), then the foot swings one stride forward
    (eased) in an arc :data:`LIFT_M` high, levelling out on the way.
    """
    stride = SPEED_M_S / STRIDE_HZ
    u = t * STRIDE_HZ + side_phase
    k = math.floor(u)
    frac = u - k
    plant = (k - side_phase) * stride + PLANT_AHEAD * stride
    pitch = math.radians(PITCH_DEG)
    if frac < HEEL_OFF:
        return plant, 0.0, 0.0, 0.0
    if frac < STANCE:
        return plant, 0.0, pitch * (frac - HEEL_OFF) / (STANCE - HEEL_OFF), 0.0
    s = (frac - STANCE) / (1.0 - STANCE)
    ease = (1.0 - math.cos(math.pi * s)) / 2.0
    level = max(0.0, 1.0 - s / 0.7)
    return plant + stride * ease, LIFT_M * math.sin(math.pi * s), pitch * level * level, min(1.0, 3.0 * s)


def _rolled(v, angle: float):  # type: ignore[no-untyped-def]
    """``v`` turned by ``angle`` about the forward axis (z)."""
    import numpy as np

    c, s = math.cos(angle), math.sin(angle)
    return np.array([v[0] * c - v[1] * s, v[0] * s + v[1] * c, v[2]])


def _pitched(v, angle: float):  # type: ignore[no-untyped-def]
    """``v`` (file units, the foot's own direction at rest) turned heel up by ``angle`` about the
    side axis (x)."""
    import numpy as np

    c, s = math.cos(angle), math.sin(angle)
    return np.array([v[0], v[1] * c - v[2] * s, v[1] * s + v[2] * c])


def standing_height(skeleton) -> float:  # type: ignore[no-untyped-def]
    """The root's mean height (file units) over the ground ``y = 0``: at each heel strike, the
    lowest moment, the hip reaches the ankle :data:`PLANT_AHEAD` of a stride ahead at :data:`REACH` of the leg."""
    import ik_viewer

    rest = ik_viewer.forward_kinematics(skeleton, skeleton.rest_pose())  # bone end points; the root at 0
    hip = rest[skeleton.index("lhipjoint")]
    ankle = rest[skeleton.index("ltibia")]
    leg = skeleton.bone("lfemur").length + skeleton.bone("ltibia").length
    ankle_up = ankle[1] - rest[:, 1].min()  # above the ground with the foot as at rest, toes down
    ahead = PLANT_AHEAD * SPEED_M_S / STRIDE_HZ / M_PER_UNIT
    sideways = FOOT_X_M / M_PER_UNIT - hip[0]
    drop = math.sqrt((REACH * leg) ** 2 - ahead**2 - sideways**2)
    return ankle_up + drop - hip[1] + BOB_M / M_PER_UNIT


def walk(skeleton, hip_height: float):  # type: ignore[no-untyped-def]
    """The walk's poses, ``(n_frames, n_dofs)`` radians: :func:`_upper_frame` for the root, the
    spine and the arms, and each leg's hip, knee, ankle and toes solved for its ankle's, ball's
    and toe tip's targets (:func:`foot_targets`), warm-started from the frame before."""
    import numpy as np

    import ik_viewer

    rest = ik_viewer.forward_kinematics(skeleton, skeleton.rest_pose())
    lift = np.array([0.0, 1.0, 0.0]) / M_PER_UNIT
    values = np.zeros((int(SECONDS * FPS), skeleton.n_dofs))
    last: np.ndarray | None = None
    for i in range(len(values)):
        t = i / FPS
        frame = _upper_frame(t, hip_height)
        row = skeleton.pose_from_dict({b: dict(zip(skeleton.bone(b).dofs, v)) for b, v in frame.items()}).values.copy()
        for side, sign, phase in (("l", 1.0, 0.0), ("r", -1.0, 0.5)):
            bones = (f"{side}femur", f"{side}tibia", f"{side}foot", f"{side}toes")
            leg = np.zeros(skeleton.n_dofs, dtype=bool)
            for b in bones:
                leg[skeleton.bone(b).dof_slice] = True
            if last is not None:
                row[leg] = last[leg]  # warm start: the last frame's leg
            z, up, pitch, toes_turn = foot_targets(t, phase)
            hip, a0, b0, t0 = (rest[skeleton.index(f"{side}{b}")] for b in ("hipjoint", "tibia", "foot", "toes"))
            # The rest pose's legs splay out; walking, they hang nearly straight down: the foot's
            # rest shape turned by the difference, so it lands flat.
            splay = math.atan2(abs(a0[0] - hip[0]), hip[1] - a0[1]) - math.atan2(
                abs(FOOT_X_M / M_PER_UNIT - abs(hip[0])), hip[1] - a0[1]
            )
            heel_ball, ball_tip = _rolled(b0 - a0, -sign * splay), _rolled(t0 - b0, -sign * splay)
            # The ball: on the foot's path, as high over the ground (y = 0) as puts the toes' tip on it.
            ball = np.array([sign * FOOT_X_M / M_PER_UNIT, -ball_tip[1], b0[2] + z / M_PER_UNIT])
            ball = ball + up * lift
            ankle = ball - _pitched(heel_ball, pitch)
            tip = ball + _pitched(ball_tip, pitch * toes_turn)
            r = ik_viewer.solve_ik(
                skeleton,
                ik_viewer.Pose(row),
                {f"{side}tibia": ankle, f"{side}foot": ball, f"{side}toes": tip},
                poles={f"{side}tibia": ankle + (0.0, hip_height / 2, 0.5 / M_PER_UNIT)},  # the knee points forward
                start=f"{side}femur",
                max_iterations=300,
            )
            row[leg] = r.pose.values[leg]
        values[i] = row
        last = row
    return values


def amc_text(skeleton, values, speedup: float = 1.0) -> str:  # type: ignore[no-untyped-def]
    """The AMC of ``values`` (``(n_frames, n_dofs)`` radians), the root's forward move scaled by ``speedup``."""
    import ik_viewer

    title = "Walk cycle" if speedup == 1.0 else f"Walk cycle with the root {speedup:g}x too fast (foot skate)"
    out = [
        f"# {title} written by ik-viewer's scripts/make_default_data.py",
        f"# {FPS} frames per second",
        ":FULLY-SPECIFIED",
        ":DEGREES",
    ]
    order = ["root"] + [b["name"] for b in bones() if b["dofs"]]
    tz = skeleton.dof_index("root", "tz")
    for n in range(len(values)):
        row = values[n].copy()
        row[tz] *= speedup
        frame = skeleton.pose_to_dict(ik_viewer.Pose(row))
        out.append(str(n + 1))
        out += [name + " " + " ".join(_num(v) for v in frame[name].values()) for name in order]
    return "\n".join(out) + "\n"


def write(folder: Path) -> None:
    """Write humanoid.asf, humanoid_walk.amc and humanoid_skate.amc into ``folder``."""
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    import ik_viewer

    folder.mkdir(parents=True, exist_ok=True)
    asf = folder / "humanoid.asf"
    asf.write_text(asf_text(), encoding="utf-8")
    skeleton = ik_viewer.load_asf(asf)
    values = walk(skeleton, round(standing_height(skeleton), 4))
    (folder / "humanoid_walk.amc").write_text(amc_text(skeleton, values), encoding="utf-8")
    (folder / "humanoid_skate.amc").write_text(amc_text(skeleton, values, SKATE_SPEEDUP), encoding="utf-8")


if __name__ == "__main__":
    write(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent.parent / "data" / "asf_amc")
