"""Write the bundled humanoid skeleton, walk and skating walk (data/asf_amc/humanoid*.asf/amc).

The skeleton uses the CMU bone names and hierarchy with this project's own
proportions (a 1.75 m adult) and joint limits, in CMU-style units
(``length 0.45``: one unit is 0.0254 / 0.45 m). The walk is a 3 s cycle at
120 fps built from sinusoids that stay inside the limits. ``humanoid_skate.amc``
is the same walk with the root moving 10 % too fast (``SKATE_SPEEDUP``), so its
planted feet slide: the clip to try the foot-skate cleanup on.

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


def _walk_frame(t: float, hip_height: float, speedup: float = 1.0) -> dict[str, list[float]]:
    """Bone values (degrees, file units) at time t seconds; ``speedup`` scales the root's speed."""
    w = 2 * math.pi * STRIDE_HZ * t
    s, c = math.sin(w), math.cos(w)
    speed = speedup * 1.3 / M_PER_UNIT  # 1.3 m/s forward along +z
    f = {
        "root": [0.0, hip_height + 0.02 / M_PER_UNIT * math.cos(2 * w), speed * t, 2.0, 4.0 * s, 2.0 * c],
        "lowerback": [4.0, -3.0 * s, 1.0 * c],
        "upperback": [2.0, -3.0 * s, 0.0],
        "thorax": [1.0, -2.0 * s, 0.0],
        "lowerneck": [-3.0, 2.0 * s, 0.0],
        "upperneck": [-2.0, 2.0 * s, 0.0],
        "head": [2.0, 1.0 * s, 0.0],
    }
    for side, phase in (("l", 0.0), ("r", math.pi)):
        sp, cp = math.sin(w + phase), math.cos(w + phase)
        swing = max(0.0, math.sin(w + phase + 0.6))  # knee bends while the leg swings
        mirror = 1.0 if side == "l" else -1.0
        f[f"{side}femur"] = [-25.0 * sp - 5.0, 0.0, 3.0 * mirror]
        f[f"{side}tibia"] = [5.0 + 55.0 * swing]
        f[f"{side}foot"] = [8.0 * cp, 0.0]
        f[f"{side}toes"] = [-10.0 * max(0.0, -cp)]
        f[f"{side}clavicle"] = [0.0, 0.0]
        f[f"{side}humerus"] = [25.0 * sp, 0.0, -70.0 * mirror]
        f[f"{side}radius"] = [25.0 + 15.0 * max(0.0, sp)]
        f[f"{side}wrist"] = [0.0]
        f[f"{side}hand"] = [0.0, 0.0]
        f[f"{side}fingers"] = [10.0]
        f[f"{side}thumb"] = [0.0, 0.0]
    return f


def amc_text(hip_height: float, speedup: float = 1.0) -> str:
    title = "Walk cycle" if speedup == 1.0 else f"Walk cycle with the root {speedup:g}x too fast (foot skate)"
    out = [
        f"# {title} written by ik-viewer's scripts/make_default_data.py",
        f"# {FPS} frames per second",
        ":FULLY-SPECIFIED",
        ":DEGREES",
    ]
    order = ["root"] + [b["name"] for b in bones() if b["dofs"]]
    for n in range(int(SECONDS * FPS)):
        frame = _walk_frame(n / FPS, hip_height, speedup)
        out.append(str(n + 1))
        out += [name + " " + " ".join(_num(v) for v in frame[name]) for name in order]
    return "\n".join(out) + "\n"


def write(folder: Path) -> None:
    """Write humanoid.asf, humanoid_walk.amc and humanoid_skate.amc into ``folder``."""
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    import ik_viewer

    folder.mkdir(parents=True, exist_ok=True)
    asf = folder / "humanoid.asf"
    asf.write_text(asf_text(), encoding="utf-8")
    skeleton = ik_viewer.load_asf(asf)
    rest = ik_viewer.forward_kinematics(skeleton, skeleton.rest_pose())
    hip_height = round(-float(rest[:, 1].min()) + 0.02 / M_PER_UNIT, 4)  # toes 2 cm clear of y = 0
    (folder / "humanoid_walk.amc").write_text(amc_text(hip_height), encoding="utf-8")
    (folder / "humanoid_skate.amc").write_text(amc_text(hip_height, SKATE_SPEEDUP), encoding="utf-8")


if __name__ == "__main__":
    write(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent.parent / "data" / "asf_amc")
