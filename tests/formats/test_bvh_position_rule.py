"""BVH position channels as Blender reads them (BVH.md): a channel replaces that component of OFFSET.

A file written by the additive rule (channels near zero while OFFSET is not) is
told apart and read by that rule; one warning names the rule whenever the two
would place a joint differently. What ik-viewer writes reads alike by both rules
where it can. Positions are checked against the reference FK of
``test_bvh_reference`` (independent code), by the rule each file was written by.
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from bvh_reference import check_against_reference, parse, positions
from samples import ROOT6, ZXY, bvh_text, bvh_tree, humanoid

import ik_viewer
from ik_viewer.cli import main
from ik_viewer.formats.bvh import PositionRuleWarning, format_bvh, load_bvh, to_bvh
from ik_viewer.resources import default_motion_path

# Hips 35 units up at rest; a disconnected Chest with 6 channels, as Blender exports them.
BLENDER_STYLE = bvh_tree(
    ("Hips", "0 35 0", ROOT6, [("Chest", "0 10 2", ROOT6, "0 8 0"), ("Leg", "4 -2 0", ZXY, "0 -30 0")])
)
# The hips walk forward and bob about their rest height; the chest stays at its OFFSET.
HIPS = [(0.0, 35.0, 0.0), (1.5, 34.2, 0.3), (3.0, 35.9, 0.1), (4.5, 34.8, -0.2)]
ROT = ["10 -5 3", "0 20 -10", "-15 5 0", "30 0 8"]


def frames(rule: str) -> list[str]:
    """Frame lines of the same motion, written by ``rule`` (``"replace"`` or ``"add"``)."""
    out = []
    for (x, y, z), r in zip(HIPS, ROT):
        root = (x, y, z) if rule == "replace" else (x, y - 35.0, z)
        chest = (0.0, 10.0, 2.0) if rule == "replace" else (0.0, 0.0, 0.0)
        out.append(" ".join(f"{v!r}" for v in (*root,)) + f" {r} " + " ".join(map(repr, chest)) + f" {r} {r}")
    return out


def load_recorded(path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        skel, motion = load_bvh(path)
    return skel, motion, [str(w.message) for w in caught if issubclass(w.category, PositionRuleWarning)]


def hips_height(skel, motion) -> np.ndarray:
    return ik_viewer.bone_frames(skel, motion.values).start_world[:, skel.bone("Hips").index, 1]


def test_blender_style_channels_replace_offset(write):
    text = bvh_text(BLENDER_STYLE, frames("replace"))
    skel, motion, said = load_recorded(write("b.bvh", text))
    check_against_reference(text, skel, motion, 1e-12, "replace")
    np.testing.assert_allclose(hips_height(skel, motion), [y for _, y, _ in HIPS], atol=1e-12)  # not 70
    assert len(said) == 1
    assert "replacing OFFSET, as Blender does" in said[0] and "Hips would move by 35" in said[0], said


def test_a_file_written_by_the_additive_rule_is_read_by_it(write):
    text = bvh_text(BLENDER_STYLE, frames("add"))
    skel, motion, said = load_recorded(write("a.bvh", text))
    check_against_reference(text, skel, motion, 1e-12, "add")
    np.testing.assert_allclose(hips_height(skel, motion), [y for _, y, _ in HIPS], atol=1e-12)
    assert len(said) == 1 and "read as added to OFFSET" in said[0], said
    # the same motion either way
    again, motion2, _ = load_recorded(write("b.bvh", bvh_text(BLENDER_STYLE, frames("replace"))))
    np.testing.assert_allclose(
        ik_viewer.forward_kinematics(again, motion2), ik_viewer.forward_kinematics(skel, motion), atol=1e-12
    )


def test_no_warning_where_the_rules_agree(write):
    plain = bvh_text(
        "ROOT r\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
        " JOINT a\n {\n  OFFSET 0 3 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "  End Site\n  {\n   OFFSET 0 1 0\n  }\n }\n}",
        ["1 50 2 10 20 30 0 0 0"],
    )
    *_, said = load_recorded(write("p.bvh", plain))
    assert said == []
    *_, said = load_recorded(write("z.bvh", bvh_text(BLENDER_STYLE, [])))  # no frames: no positions to differ
    assert said == []


def test_the_command_line_prints_the_rule_in_one_warning_line(write, capsys):
    path = write("b.bvh", bvh_text(BLENDER_STYLE, frames("replace")))
    assert main(["fk", str(path), "--frame", "2", "--json"]) == 0
    out = capsys.readouterr()
    lines = out.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"warning: {path}: position channels read as replacing OFFSET")
    assert json.loads(out.out)["bones"]["Hips"]["start"] == pytest.approx(list(HIPS[1]))


def both_rules_agree(text: str) -> None:
    """Every joint of every frame is placed alike by the two rules (the reference FK)."""
    joints, values, _ = parse(text)
    for f in values:
        for a, b in zip(positions(joints, f, "replace")[0], positions(joints, f, "add")[0]):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)


def test_what_is_written_reads_alike_by_both_rules(write):
    # ASF/AMC to BVH: the root OFFSET is 0 and only the root has position channels
    skel = humanoid()
    motion = ik_viewer.load_amc(default_motion_path(), skel)
    text = format_bvh(skel, ik_viewer.Motion(motion.values[:5], motion.frame_numbers[:5]))
    both_rules_agree(text)
    joints, _, _ = parse(text)
    assert not joints[0].offset.any()
    assert [j.name for j in joints if any(c.endswith("position") for c in j.channels)] == ["root"]
    # a Blender-style file re-written: the static position channels of its disconnected bone are dropped
    bvh_skel, bvh_motion, _ = load_recorded(write("b.bvh", bvh_text(BLENDER_STYLE, frames("replace"))))
    again = format_bvh(bvh_skel, bvh_motion, order=None)
    both_rules_agree(again)
    joints, _, _ = parse(again)
    assert [len(j.channels) for j in joints] == [6, 3, 3]
    skel2, motion2, said = load_recorded(write("again.bvh", again))
    assert said == []
    np.testing.assert_allclose(
        ik_viewer.forward_kinematics(skel2, motion2), ik_viewer.forward_kinematics(bvh_skel, bvh_motion), atol=1e-9
    )


def test_a_moving_joint_that_would_pass_for_additive_is_written_with_offset_zero(write):
    # Chest moves, and in most frames sits back at its parent's joint. The hips' rest height tells the file's
    # rule; once the root OFFSET is written as 0, the chest's channels (near zero, OFFSET not) would not.
    text = bvh_text(BLENDER_STYLE, frames("replace")).replace(" 0.0 10.0 2.0 ", " 0.0 0.0 0.0 ")
    lines = text.splitlines()
    lines[-1] = lines[-1].replace(" 0.0 0.0 0.0 ", " 0.0 10.0 2.0 ")
    text = "\n".join(lines) + "\n"
    skel, motion, said = load_recorded(write("m.bvh", text))
    assert len(said) == 1 and "replacing OFFSET" in said[0]
    check_against_reference(text, skel, motion, 1e-12, "replace")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = format_bvh(skel, motion, order=None)
        to_bvh(skel, motion, order=None)
    wrote = [str(w.message) for w in caught if issubclass(w.category, PositionRuleWarning)]
    assert len(wrote) == 2 and "Chest" in wrote[0] and "written as 0" in wrote[0], wrote
    both_rules_agree(out)
    skel2, motion2, said = load_recorded(write("out.bvh", out))
    assert said == []
    a = ik_viewer.bone_frames(skel, motion.values).start_world
    b = ik_viewer.bone_frames(skel2, motion2.values).start_world
    for name in ("Hips", "Chest", "Leg"):
        np.testing.assert_allclose(b[:, skel2.bone(name).index], a[:, skel.bone(name).index], atol=1e-9)


def test_the_viewer_shows_the_rule_when_it_loads_the_file(write):
    from ik_viewer.viewer import intents as it
    from ik_viewer.viewer.camera import Viewport
    from ik_viewer.viewer.controller import Controller, build_state

    skel = humanoid()
    vp = Viewport(0, 0, 800, 600)
    c = Controller(build_state(skel, "humanoid.asf", None, None, viewport=vp), vp)
    path = write("b.bvh", bvh_text(BLENDER_STYLE, frames("replace")))
    c.apply(it.LoadSkeleton(str(path)))
    assert c.state.error is None
    assert "warning: " in c.state.message and "position channels read as replacing OFFSET" in c.state.message
    assert len(c.state.motion) == len(HIPS)


@pytest.mark.gl
def test_render_says_the_rule_once(write, tmp_path, capsys):
    path = write("b.bvh", bvh_text(BLENDER_STYLE, frames("replace")))
    assert main(["render", str(path), "--out", str(tmp_path / "b.png"), "--size", "64x48"]) == 0
    lines = [line for line in capsys.readouterr().err.splitlines() if line.startswith("warning:")]
    assert len(lines) == 1 and "position channels read as replacing OFFSET" in lines[0], lines


def test_a_negligible_offset_component_does_not_count():
    # An ASF direction's rounding residue (1e-148) is written as 0: the writer's decision must be the reader's.
    from ik_viewer.formats.bvh._hierarchy import EndSite, Joint, position_rule

    def tree(z: float) -> Joint:
        b4 = Joint("b4", (0.0, -2.0, z), ("tx", "ty", "tz"), [EndSite((0.0, 1.0, 0.0))])
        return Joint("root", (0.0, 0.0, 0.0), ("rx",), [b4])

    values = np.array([[0.0, 0.0, -0.317, -1.0806]])
    assert position_rule(tree(9.3e-149), values)[0] == position_rule(tree(0.0), values)[0] == "add"
