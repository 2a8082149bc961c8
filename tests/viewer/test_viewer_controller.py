"""The controller, intents, input handling and --dump-state, all without a window or GL."""

from __future__ import annotations

import json
import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from samples import sample

from ik_viewer import IKSettings, load_amc, load_asf
from ik_viewer.errors import IKViewerError, SettingsError
from ik_viewer.model.fk import bone_frames
from ik_viewer.resources import default_motion_path, default_skeleton_path
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.controller import (
    Controller,
    build_state,
    default_effector,
    default_start,
    option_intents,
    skeleton_in_view,
    solve_problem,
)
from ik_viewer.viewer.dump import state_json, write_state
from ik_viewer.viewer.interaction import CONTROLS, Mode, Pointer, TargetTrail, controls_markdown, key_intents
from ik_viewer.viewer.render.scene import (
    CHAIN,
    EFFECTOR,
    LOCKED,
    PARTLY_LOCKED,
    TARGET,
    bone_colors,
    build_scene,
    chain_bones,
)

VP = Viewport(360, 0, 920, 720)
BAD_ASF = ":version 1.10\n:name bad\n:units\n  length 1\n:root\n  order TX TY TZ RX RY RZ\n  bogus line\n"


def drag_target_by(c: Controller, offset: np.ndarray) -> None:
    c.apply(it.BeginDrag())
    c.apply(it.SetTarget(tuple(c.state.target + offset)))
    for _ in range(5):
        c.tick(1 / 60)
    c.apply(it.EndDrag())


# -- start-up ------------------------------------------------------------------------------
def test_defaults_a_hand_effector_and_a_start_bone_that_is_its_ancestor(ctl: Controller) -> None:
    s = ctl.state
    assert s.end_bone == "rfingers" and s.start_bone == "lowerback"
    assert s.skeleton.index(s.start_bone) in s.skeleton.ancestors(s.skeleton.index(s.end_bone))
    assert np.allclose(s.target, s.effector_position)  # no jump at start
    assert np.array_equal(s.pose.values, s.motion[0].values)  # type: ignore[index]
    # CMU units: 1.75 m tall figure.
    assert s.scale == pytest.approx(0.0254 / 0.45)
    assert 1.5 < s.height_m < 2.0


def test_default_effector_without_cmu_names_is_the_deepest_leaf() -> None:
    from ik_viewer import Skeleton
    from ik_viewer.model.skeleton import Bone

    eye = np.eye(3)
    lim = np.zeros((0, 2))
    bones = (
        Bone("root", 0, -1, np.array([0.0, 1.0, 0.0]), 0.0, eye, (), lim, 0),
        Bone("a", 1, 0, np.array([0.0, 1.0, 0.0]), 1.0, eye, (), lim, 0),
        Bone("b", 2, 1, np.array([0.0, 1.0, 0.0]), 1.0, eye, (), lim, 0),
        Bone("c", 3, 0, np.array([1.0, 0.0, 0.0]), 1.0, eye, (), lim, 0),
    )
    sk = Skeleton(bones)
    assert default_effector(sk) == "b"
    assert default_start(sk, "b") == "a"


def test_cli_options_end_start_target_lock(humanoid_walk) -> None:  # type: ignore[no-untyped-def]
    skel, _ = humanoid_walk
    c = Controller(build_state(skel, "x.asf"))
    options = option_intents(
        end="lhand", start="lclavicle", target=(1, 2, 3), locks=[("lhumerus", ("rx",)), ("lradius", ())]
    )
    c.apply_all(options, strict=True)
    s = c.state
    assert (s.end_bone, s.start_bone) == ("lhand", "lclavicle")
    assert np.allclose(s.target, [1, 2, 3]) and s.needs_solve
    assert s.locked == {"lhumerus": {"rx"}, "lradius": set(skel.bone("lradius").dofs)}
    assert s.error is None


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"end": "nope"}, "unknown bone"),
        ({"end": "lhand", "start": "rclavicle"}, "valid start bones"),
        ({"locks": [("lhumerus", ("tx",))]}, "has no dof"),
        ({"locks": [("lhipjoint", ())]}, "cannot lock bone 'lhipjoint': it has no DOFs"),  # as solve says
        ({"target": (1.0, float("nan"), 3.0)}, "target must be finite"),
    ],
)
def test_bad_cli_options_raise_project_errors(humanoid_walk, kwargs, message) -> None:  # type: ignore[no-untyped-def]
    c = Controller(build_state(humanoid_walk[0], "x.asf"))
    with pytest.raises(IKViewerError, match=message):
        c.apply_all(option_intents(**kwargs), strict=True)
    # Without strict, the same intents only show the error.
    c.apply_all(option_intents(**kwargs))
    assert c.state.error is not None and re.search(message, c.state.error)


def test_strict_apply_raises_where_the_panel_shows_the_error(ctl: Controller, tmp_path: Path) -> None:
    with pytest.raises(IKViewerError, match="missing.amc"):
        ctl.apply(it.LoadMotion(str(tmp_path / "missing.amc")), strict=True)
    with pytest.raises(SettingsError, match="fps must be"):
        ctl.apply(it.SetFps(0), strict=True)
    assert ctl.state.error is None and ctl.state.fps == 120.0  # nothing was changed or shown
    ctl.apply(it.SetFps(0))
    assert "fps must be" in (ctl.state.error or "")


# -- the solver through intents --------------------------------------------------------
def test_moving_the_target_makes_the_effector_follow(ctl: Controller) -> None:
    s = ctl.state
    start = s.effector_position.copy()
    drag_target_by(ctl, np.array([1.0, 1.5, 1.0]))
    assert np.linalg.norm(s.effector_position - start) > 1.5
    assert np.linalg.norm(s.effector_position - s.target) < s.solver.epsilon
    assert s.status.converged and len(s.status.history) == s.status.iterations + 1
    assert len(s.status.history) >= 1 and s.status.history[-1] < s.solver.epsilon


def test_locked_dof_does_not_change_while_dragging(ctl: Controller) -> None:
    s = ctl.state
    i = s.skeleton.dof_index("rhumerus", "rx")
    before = s.pose.values.copy()
    ctl.apply(it.SetLock("rhumerus", "rx", True))
    drag_target_by(ctl, np.array([2.0, 2.0, 1.0]))
    assert s.pose.values[i] == before[i]
    moved = np.flatnonzero(~np.isclose(s.pose.values, before))
    assert moved.size > 0 and i not in moved
    ctl.apply(it.SetLock("rhumerus", "rx", False))
    assert "rhumerus" not in s.locked  # no empty sets: they would lock the whole bone


def test_lock_all_freezes_everything_and_unlock_all_frees_it(ctl: Controller) -> None:
    s = ctl.state
    ctl.apply(it.LockAll())
    before = s.pose.values.copy()
    drag_target_by(ctl, np.array([2.0, 0.0, 0.0]))
    assert np.array_equal(s.pose.values, before)
    ctl.apply(it.UnlockAll())
    assert s.locked == {}
    ctl.apply(it.Solve())
    assert not np.array_equal(s.pose.values, before)


def test_solve_continuously_off_leaves_solving_to_step_and_solve(ctl: Controller) -> None:
    s = ctl.state
    ctl.apply(it.SetSolveContinuously(False))
    before = s.pose.values.copy()
    ctl.apply(it.SetTarget(tuple(s.target + [0.0, 1.0, 1.0])))
    ctl.tick(1 / 60)
    assert np.array_equal(s.pose.values, before)
    err0 = np.linalg.norm(s.effector_position - s.target)
    ctl.apply(it.StepSolver())
    assert s.status.iterations == 1
    err1 = np.linalg.norm(s.effector_position - s.target)
    assert err1 < err0
    ctl.apply(it.Solve())
    assert np.linalg.norm(s.effector_position - s.target) < s.solver.epsilon
    # The plot's data: the error at the start of this solve, then after each iteration.
    h = s.status.history
    assert len(h) == s.status.iterations + 1 >= 2
    assert h[0] == pytest.approx(err1) and h[-1] == pytest.approx(s.status.error) and h[-1] < h[0]
    ctl.apply(it.ResetPose())
    assert np.array_equal(s.pose.values, before) and np.allclose(s.target, s.effector_position)


def test_unlock_all_lets_the_arm_follow_with_continuous_solving(ctl: Controller) -> None:
    # Lock all, drag, Unlock all: the arm stayed, "Unstable 0 it ... stalled", until the target moved.
    s = ctl.state
    ctl.apply(it.LockAll())
    drag_target_by(ctl, np.array([1.0, 1.5, 1.0]))
    assert not s.status.converged and s.status.iterations == 0
    assert np.linalg.norm(s.effector_position - s.target) > 1.0
    ctl.apply(it.UnlockAll())
    assert s.status.reason == "not solved" and s.status.iterations == 0  # the locks changed: a new problem
    ctl.tick(1 / 60)
    assert np.linalg.norm(s.effector_position - s.target) < s.solver.epsilon
    assert s.status.converged and s.status.iterations >= 1 and s.status.reason == "converged"


def test_the_status_describes_the_current_pose_and_target_without_solving(ctl: Controller) -> None:
    # Continuous solving off, drag: the status still said "Stable, converged", hand far from the target.
    s = ctl.state
    ctl.apply(it.SetSolveContinuously(False))
    assert s.status.converged  # the target starts on the effector
    drag_target_by(ctl, np.array([0.0, 2.0, 1.0]))
    far = float(np.linalg.norm(s.effector_position - s.target))
    assert far > 1.0
    st = s.status
    assert not st.converged and st.iterations == 0 and st.reason == "not solved"
    assert st.error == pytest.approx(far) and st.history == pytest.approx((far,))
    ctl.apply(it.Solve())
    assert s.status.converged and s.status.error < s.solver.epsilon
    # Anything that changes the pose or the problem re-measures it: a frame, a reset, a pin, a lock, settings.
    ctl.apply(it.SetTarget(tuple(s.target + [1.0, 0.0, 0.0])))
    assert not s.status.converged and s.status.error == pytest.approx(1.0, abs=s.solver.epsilon)
    ctl.apply(it.ResetPose())
    assert s.status.converged and s.status.error < 1e-9 and s.status.iterations == 0
    ctl.apply(it.SetTarget(tuple(s.target + [1.0, 0.0, 0.0])))
    ctl.apply(it.SetSolver(replace(s.solver, epsilon=2.0)))
    assert s.status.converged and s.status.error == pytest.approx(1.0, abs=1e-3)  # within the new epsilon
    ctl.apply(it.SetFrame(30))
    assert s.status.converged and s.status.error < 1e-9  # the target jumped onto the effector


def test_steps_add_iterations_to_one_history_until_the_target_moves(ctl: Controller) -> None:
    s = ctl.state
    ctl.apply(it.SetSolveContinuously(False))
    ctl.apply(it.SetSolver(replace(s.solver, step=0.2)))  # the original's small steps: many to converge
    ctl.apply(it.SetTarget(tuple(s.target + [0.0, 2.0, 2.0])))
    err0 = s.status.error
    errors = []
    for k in range(1, 5):
        ctl.apply(it.StepSolver())
        st = s.status
        errors.append(float(np.linalg.norm(s.effector_position - s.target)))
        assert st.iterations == k and len(st.history) == k + 1  # each Step is one more point of the plot
        assert st.history[0] == pytest.approx(err0) and st.history[-1] == pytest.approx(errors[-1])
        assert st.error == pytest.approx(errors[-1]) and not st.converged and st.reason == "stepped"
    assert all(b < a for a, b in zip([err0, *errors], errors))
    ctl.tick(1 / 60)  # continuous solving is off: a frame changes nothing
    assert s.status.iterations == 4
    ctl.apply(it.SetTarget(tuple(s.target + [0.0, -0.5, 0.0])))  # the target moves: a new history
    assert s.status.iterations == 0 and len(s.status.history) == 1
    ctl.apply(it.StepSolver())
    assert s.status.iterations == 1 and len(s.status.history) == 2
    ctl.apply(it.StepSolver())
    ctl.apply(it.ResetPose())  # and a reset starts over too
    assert s.status.iterations == 0 and s.status.history == pytest.approx((0.0,), abs=1e-9)


def test_a_continuing_solve_adds_to_its_history_across_frames(ctl: Controller) -> None:
    s = ctl.state
    ctl.apply(it.SetSolver(replace(s.solver, max_iterations=1, restarts=0)))
    ctl.apply(it.SetTarget(tuple(s.target + [0.0, 2.0, 2.0])))
    for _ in range(40):
        ctl.tick(1 / 60)
    st = s.status
    assert st.converged and st.iterations >= 2 and len(st.history) == st.iterations + 1
    assert list(st.history) == sorted(st.history, reverse=True)  # the lowest error so far: never rises


def test_solver_settings_are_one_iksettings_replaced_whole(ctl: Controller) -> None:
    assert ctl.state.solver == IKSettings()  # the solver's own defaults, nothing of the viewer's
    new = replace(ctl.state.solver, method="sdls", step=0.5, max_iterations=7, damping=0.2, epsilon=1e-2, limits=False)
    ctl.apply(it.SetSolver(new))
    cfg = ctl.state.solver
    assert cfg is new
    assert (cfg.method, cfg.step, cfg.max_iterations, cfg.damping, cfg.epsilon, cfg.limits) == (
        "sdls",
        0.5,
        7,
        0.2,
        1e-2,
        False,
    )
    # An invalid copy cannot be made, so it never reaches the controller (the panel shows the error).
    with pytest.raises(SettingsError, match=r"step must be in \(0, 1\], got 1.5"):
        it.SetSolver(replace(cfg, step=1.5))
    assert ctl.state.solver.step == 0.5 and ctl.state.error is None
    # Step runs one iteration without changing the settings.
    ctl.apply(it.SetSolveContinuously(False))
    ctl.apply(it.SetTarget(tuple(ctl.state.target + [0.0, 1.0, 1.0])))
    ctl.apply(it.StepSolver())
    assert ctl.state.status.iterations == 1 and ctl.state.solver.max_iterations == 7


def test_chain_selection(ctl: Controller) -> None:
    s = ctl.state
    ctl.apply(it.SetEffector("LHAND"))  # names are case-insensitive
    assert s.end_bone == "lhand"
    assert s.start_bone in ("lowerback",)  # still an ancestor, so kept
    assert np.allclose(s.target, s.effector_position)
    ctl.apply(it.SetStart("lclavicle"))
    assert s.start_bone == "lclavicle"
    ctl.apply(it.SetStart("rclavicle"))
    assert s.start_bone == "lclavicle" and "valid start bones" in (s.error or "")
    ctl.apply(it.SetEffector("rfoot"))  # lclavicle is not an ancestor: a valid default is chosen
    assert s.skeleton.index(s.start_bone) in s.skeleton.ancestors(s.skeleton.index("rfoot"))


def test_pins_hold_their_effectors_while_another_moves(ctl: Controller) -> None:
    s = ctl.state
    ctl.apply(it.SetEffector("lhand"))
    ctl.apply(it.AddPin())
    pinned = s.effector_position.copy()
    ctl.apply(it.SetEffector("rhand"))
    targets, start = ctl.solve_targets()
    assert set(targets) == {"rhand", "lhand"}
    assert s.skeleton.index(start) in s.skeleton.ancestors(s.skeleton.index("lhand"))
    drag_target_by(ctl, np.array([0.0, 1.5, 1.0]))
    lhand = s.frames.end_world[s.skeleton.index("lhand")]
    assert np.linalg.norm(lhand - pinned) < 10 * s.solver.epsilon
    assert np.linalg.norm(s.effector_position - s.target) < 10 * s.solver.epsilon
    ctl.apply(it.RemovePin("lhand"))
    assert s.pins == {}


def mouse_drag_target(c: Controller, dx: float, dy: float, steps: int = 10) -> None:
    """Press on the drawn target and drag it by (dx, dy) pixels, a solve per step, as the window does."""
    s, p = c.state, Pointer()
    px, py, _ = s.camera.project(s.target * s.scale, VP)
    out = p.press(0, px, py, False, s, build_scene(s), VP)
    assert out == [it.BeginDrag()], "the press did not grab the target"
    c.apply_all(out)
    for k in range(1, steps + 1):
        c.apply_all(p.move(px + dx * k / steps, py + dy * k / steps, s, VP))
        c.tick(1 / 60)
    c.apply_all(p.release(0, px + dx, py + dy))
    for _ in range(20):
        c.tick(1 / 60)


def chain_dofs(s) -> set[int]:  # type: ignore[no-untyped-def]
    """Pose indices of the DOFs of the highlighted chain (effector up to the start bone)."""
    skel = s.skeleton
    return {
        skel.bones[i].dof_start + k
        for i in chain_bones(skel, s.end_bone, s.start_bone)
        for k in range(len(skel.bones[i].dofs))
    }


def drag_the_chain(c: Controller, dx: float, dy: float) -> np.ndarray:
    """Drag the target by ``(dx, dy)`` pixels; some DOF moved, and only the highlighted chain's. The pose before."""
    before = c.state.pose.values.copy()
    mouse_drag_target(c, dx, dy)
    changed = set(np.flatnonzero(c.state.pose.values != before).tolist())
    assert changed and changed <= chain_dofs(c.state)
    return before


def assert_unmoved(c: Controller, before: np.ndarray, bones: tuple[str, ...]) -> None:
    """The DOFs of ``bones`` are as in the pose ``before``, to the bit."""
    for bone in bones:
        sl = c.state.skeleton.bone(bone).dof_slice
        assert np.array_equal(c.state.pose.values[sl], before[sl]), bone


def test_a_pin_outside_the_chain_is_held_and_the_root_stays(cmu_ctl: Controller) -> None:
    # The user's report: pin the left foot, pick the right forearm (start still
    # lowerback), drag ~200 px. The pin widened the start to the root, whose
    # rotation went from (5.6, -12.3, -0.2) to (286, 178, 123) degrees.
    c = cmu_ctl
    s = c.state
    skel = s.skeleton
    c.apply(it.SetPlaying(False))
    c.apply(it.SetEffector("lfoot"))
    c.apply(it.AddPin())
    lfoot = s.effector_position.copy()
    c.apply(it.SetEffector("rradius"))
    assert s.start_bone == "lowerback"
    before = drag_the_chain(c, 200.0, -60.0)
    assert_unmoved(c, before, (skel.bones[0].name,))  # the root stays
    assert np.array_equal(s.frames.end_world[skel.index("lfoot")], lfoot)  # held: nothing that moves it is free
    targets, start = c.solve_targets()
    assert list(targets) == ["rradius"] and start == "lowerback"
    assert np.linalg.norm(s.effector_position - s.target) < 1.0  # and the arm did follow


def test_a_pin_the_chain_moves_constrains_that_chain_and_adds_no_dofs(cmu_ctl: Controller) -> None:
    c = cmu_ctl
    s = c.state
    skel = s.skeleton
    c.apply(it.SetEffector("lhand"))
    c.apply(it.AddPin())
    lhand = s.effector_position.copy()
    c.apply(it.SetEffector("rhand"))
    assert s.start_bone == "lowerback"
    targets, start = c.solve_targets()
    assert set(targets) == {"rhand", "lhand"} and start == "lowerback"  # the spine moves the left hand too
    before = drag_the_chain(c, 120.0, -80.0)
    assert_unmoved(c, before, ("lclavicle", "lhumerus", "lradius", "lwrist", "lhand"))  # the pin's arm: not the chain's
    assert np.linalg.norm(s.frames.end_world[skel.index("lhand")] - lhand) < 10 * s.solver.epsilon
    assert np.linalg.norm(s.effector_position - s.target) < 10 * s.solver.epsilon


def test_a_chain_from_the_root_moves_the_root_but_not_a_pinned_leg(cmu_ctl: Controller) -> None:
    c = cmu_ctl
    c.apply(it.SetEffector("lfoot"))
    c.apply(it.AddPin())
    c.apply(it.SetEffector("rhand"))
    c.apply(it.SetStart("root"))
    targets, start = c.solve_targets()
    assert set(targets) == {"rhand", "lfoot"} and start == "root"
    before = drag_the_chain(c, 80.0, -40.0)
    assert_unmoved(c, before, ("lhipjoint", "lfemur", "ltibia", "lfoot"))


def test_a_pin_below_only_locked_chain_dofs_is_held(cmu_ctl: Controller) -> None:
    c = cmu_ctl
    s = c.state
    c.apply(it.SetEffector("lhand"))
    c.apply(it.AddPin())
    c.apply(it.SetEffector("rhand"))
    for bone in ("lowerback", "upperback", "thorax"):
        c.apply(it.AddLocks(((bone, ()),)))
    targets, _ = c.solve_targets()
    assert list(targets) == ["rhand"]  # only the locked spine moves the left hand: it is held
    assert solve_problem(s).held == ("lhand",)


# -- files -------------------------------------------------------------------------------
def test_a_bad_file_shows_its_error_and_keeps_the_skeleton(ctl: Controller, tmp_path: Path) -> None:
    bad = tmp_path / "bad.asf"
    bad.write_text(BAD_ASF)
    before = ctl.state
    ctl.apply(it.LoadSkeleton(str(bad)))
    assert ctl.state is before
    assert ctl.state.error and "bad.asf:" in ctl.state.error
    ctl.apply(it.LoadSkeleton(str(tmp_path / "missing.asf")))
    assert ctl.state is before and "missing.asf" in (ctl.state.error or "")
    ctl.apply(it.LoadMotion(str(bad)))
    assert ctl.state.motion is before.motion and ctl.state.error
    ctl.apply(it.LoadFiles((str(tmp_path / "notes.txt"),)))
    assert "not an .asf, .amc or .bvh" in (ctl.state.error or "")
    ctl.apply(it.DismissError())
    assert ctl.state.error is None


def test_loading_a_skeleton_replaces_the_state_and_keeps_settings(ctl: Controller) -> None:
    ctl.apply(it.SetSolver(replace(ctl.state.solver, method="pinv")))
    ctl.apply(it.SetLock("rhumerus", "rx", True))
    old = ctl.state
    ctl.apply(it.LoadSkeleton(str(default_skeleton_path())))
    new = ctl.state
    assert new is not old and new.error is None
    assert new.motion is None and new.locked == {} and new.solver.method == "pinv"
    assert new.skeleton is not old.skeleton
    assert new.recent[0] == ("asf", str(default_skeleton_path()))
    ctl.apply(it.LoadFiles((str(default_motion_path()),)))
    assert ctl.state.motion is not None and ctl.state.recent[0][0] == "amc"


def test_save_pose_writes_an_amc_that_reads_back(ctl: Controller, tmp_path: Path) -> None:
    drag_target_by(ctl, np.array([0.5, 1.0, 0.5]))
    out = tmp_path / "pose.amc"
    ctl.apply(it.SavePose(str(out)))
    assert ctl.state.error is None
    back = load_amc(out, ctl.state.skeleton)
    assert np.allclose(back[0].values, ctl.state.pose.values, atol=1e-5)
    ctl.apply(it.SavePose(str(tmp_path / "no" / "such" / "dir.amc")))
    assert ctl.state.error


def test_screenshot_is_requested_from_the_window_which_reports_back(ctl: Controller) -> None:
    ctl.apply(it.Screenshot("shot.png"))
    assert ctl.state.pending_screenshot == "shot.png"
    ctl.apply(it.ScreenshotSaved("shot.png"))
    assert ctl.state.pending_screenshot is None
    assert ctl.state.message == f"saved screenshot to {Path('shot.png').absolute()}"
    ctl.apply(it.Screenshot("/no/such/dir/shot.png"))
    ctl.apply(it.ScreenshotFailed("/no/such/dir/shot.png", "cannot write /no/such/dir/shot.png: No such file"))
    assert (
        ctl.state.pending_screenshot is None and ctl.state.error == "cannot write /no/such/dir/shot.png: No such file"
    )


def test_frame_times_reach_the_state_through_intents(ctl: Controller) -> None:
    assert ctl.state.fps_measured == 0.0
    ctl.apply_all([it.FrameTimed(10.0), it.FrameTimed(30.0)])
    assert list(ctl.state.frame_ms) == [10.0, 30.0] and ctl.state.fps_measured == pytest.approx(50.0)
    ctl.apply(it.LoadSkeleton(str(default_skeleton_path())))
    assert ctl.state.fps_measured == pytest.approx(50.0)  # kept across a reload


def test_frames_always_belong_to_the_pose_shown(ctl: Controller) -> None:
    # The frames were cached by id(pose), and ids are reused once a pose is collected:
    # a new pose could be drawn with the old one's frames. Now they are computed with the pose.
    s = ctl.state
    ctl.apply(it.SetSolveContinuously(False))

    def check() -> None:
        expected = bone_frames(s.skeleton, s.pose.values)
        assert np.array_equal(s.frames.end_world, expected.end_world)
        assert np.array_equal(s.frames.G_world_bone, expected.G_world_bone)

    for k in range(10):
        ctl.apply(it.SetFrame(3 * k))
        check()
        ctl.apply(it.SetTarget(tuple(s.target + [0.5, 0.5, 0.0])))
        ctl.apply(it.StepSolver())
        check()
        ctl.apply(it.ResetPose())
        check()
    with pytest.raises(AttributeError):
        s.pose = s.skeleton.rest_pose()  # type: ignore[misc]  # a pose is only set with its frames


def test_state_for_render_is_built_from_intents_and_fails_strictly(tmp_path: Path) -> None:
    from ik_viewer.viewer.render.offscreen import state_for_render

    skel = load_asf(default_skeleton_path())
    motion = load_amc(default_motion_path(), skel)
    number = int(motion.frame_numbers[7])
    s = state_for_render(None, None, number, None, (320, 200))
    assert s.frame_index == 7 and np.array_equal(s.pose.values, motion[7].values)
    assert np.allclose(s.target, s.effector_position)
    s = state_for_render(None, None, None, (-30.0, 25.0, 10.0), (320, 200))
    assert np.allclose(s.target, (-30.0, 25.0, 10.0)) and s.status.reason != "not run"
    with pytest.raises(IKViewerError, match="no frame 99999"):
        state_for_render(None, None, 99999, None, (320, 200))
    with pytest.raises(IKViewerError, match="target must be finite"):
        state_for_render(None, None, None, (0.0, float("inf"), 0.0), (320, 200))
    with pytest.raises(IKViewerError, match="--frame needs a motion"):
        state_for_render(str(default_skeleton_path()), None, 1, None, (320, 200))


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--frame", "99999"], "error: no frame 99999 in the motion"),
        (["--target", "1", "nan", "3"], "error: target must be finite"),
        ([str(default_skeleton_path()), "--frame", "1"], "error: --frame needs a motion (AMC) file"),
    ],
)
def test_render_with_a_bad_frame_or_target_is_one_error_line_and_status_2(
    capsys, tmp_path: Path, args: list[str], message: str
) -> None:  # type: ignore[no-untyped-def]
    from ik_viewer.cli import main

    out = tmp_path / "never.png"
    assert main(["render", *args, "--out", str(out), "--size", "64x48"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(message) and err.count("\n") == 1 and not out.exists()


# -- motion ------------------------------------------------------------------------------
def test_playback_advances_by_fps_and_loops(ctl: Controller) -> None:
    s = ctl.state
    assert s.motion is not None and s.fps == 120.0
    ctl.apply(it.TogglePlay())
    assert s.playing
    ctl.tick(0.1)  # 12 frames at 120 fps
    assert s.frame_index == 12
    assert np.array_equal(s.pose.values, s.motion[12].values)
    ctl.apply(it.SetFps(30))
    ctl.tick(0.1)
    assert s.frame_index == 15
    ctl.apply(it.SetFrame(len(s.motion) - 1))
    ctl.tick(1 / 30)  # one frame at 30 fps
    assert s.frame_index == 0  # looped
    ctl.apply(it.SetLoop(False))
    ctl.apply(it.SetFrame(len(s.motion) - 2))
    ctl.tick(1.0)
    assert s.frame_index == len(s.motion) - 1 and not s.playing
    ctl.apply(it.SetFps(-1))
    assert "fps" in (s.error or "")


def test_loading_a_motion_elsewhere_reframes_the_view(humanoid_walk) -> None:  # type: ignore[no-untyped-def]
    # nctu_hw3/IK.amc puts the skeleton far from its rest place: it was loaded off-screen.
    skel = load_asf(sample("nctu_hw3/skeleton.asf"))
    c = Controller(build_state(skel, "skeleton.asf", viewport=VP), VP)
    s = c.state
    away = load_amc(sample("nctu_hw3/IK.amc"), skel)[0]
    pts = np.concatenate([bone_frames(skel, away.values).start_world, bone_frames(skel, away.values).end_world])
    assert not s.camera.sees(pts * s.scale, VP)  # where the old view would have left it
    c.apply(it.LoadMotion(str(sample("nctu_hw3/IK.amc"))))
    assert c.state.error is None and skeleton_in_view(c.state, VP)


def test_loading_a_motion_in_view_keeps_the_camera(ctl: Controller) -> None:
    s = ctl.state
    ctl.apply(it.Orbit(40, 10))
    ctl.apply(it.Zoom(-2))  # farther: the whole body stays in view
    before = (s.camera.center.copy(), s.camera.distance, s.camera.yaw, s.camera.pitch)
    ctl.apply(it.LoadMotion(str(default_motion_path())))
    assert skeleton_in_view(s, VP)
    assert (
        np.array_equal(s.camera.center, before[0]) and (s.camera.distance, s.camera.yaw, s.camera.pitch) == before[1:]
    )


def test_follow_keeps_a_walk_in_view_during_playback(ctl: Controller) -> None:
    s = ctl.state
    assert s.follow  # on by default: a new user's walk must not leave the view
    ctl.apply(it.Zoom(-1))  # a little room: frame 0 is framed tightly, and the stride is wider
    home = (s.camera.center.copy(), s.camera.distance)
    ctl.apply(it.SetFollow(False))
    ctl.apply(it.SetPlaying(True))
    seen = []
    for _ in range(150):  # 2.5 s at 60 fps: the bundled walk covers about 3 m
        ctl.tick(1 / 60)
        seen.append(skeleton_in_view(s, VP))
    assert not all(seen)  # without follow it walks out of the view
    assert np.array_equal(s.camera.center, home[0])
    ctl.apply(it.SetPlaying(False))
    ctl.apply(it.SetFrame(0))
    ctl.apply(it.SetFollow(True))
    view = (s.camera.distance, s.camera.yaw, s.camera.pitch)
    root_px = s.camera.project(s.frames.start_world[0] * s.scale, VP)
    ctl.apply(it.SetPlaying(True))
    for _ in range(150):
        ctl.tick(1 / 60)
        assert skeleton_in_view(s, VP)
        px = s.camera.project(s.frames.start_world[0] * s.scale, VP)
        assert abs(px[0] - root_px[0]) < 40  # the root stays about where it was on screen
    assert (s.camera.distance, s.camera.yaw, s.camera.pitch) == view  # only the centre moves
    assert s.frame_index > 100


# -- scene -------------------------------------------------------------------------------
def test_scene_marks_chain_effector_locked_and_target(ctl: Controller) -> None:
    s = ctl.state
    ctl.apply(it.SetLock("thorax", "rx", True))
    colors = bone_colors(s)
    chain = chain_bones(s.skeleton, s.end_bone, s.start_bone)
    assert s.skeleton.index("rhumerus") in chain and s.skeleton.index("lhumerus") not in chain
    assert tuple(colors[s.skeleton.index("rhumerus")]) == pytest.approx(CHAIN)
    assert tuple(colors[s.skeleton.index("thorax")]) == pytest.approx(PARTLY_LOCKED)  # one DOF of three
    ctl.apply(it.AddLocks((("thorax", ()),)))  # every DOF: the full lock colour
    assert tuple(bone_colors(s)[s.skeleton.index("thorax")]) == pytest.approx(LOCKED)
    assert tuple(colors[s.skeleton.index("rfingers")]) == pytest.approx(EFFECTOR)
    scene = build_scene(s)
    assert tuple(scene.spheres[-1, 4:8]) == pytest.approx(TARGET)
    assert np.allclose(scene.spheres[-1, :3], s.target * s.scale, atol=1e-5)
    assert len(scene.capsules) == sum(1 for b in s.skeleton.bones if b.length > 0)
    ctl.apply(it.ShowAxes(True))
    assert len(build_scene(s).lines) == 6 * len(s.skeleton.bones)


# -- input handling ------------------------------------------------------------------------
def test_pressing_on_the_target_and_dragging_moves_it_under_the_cursor(ctl: Controller) -> None:
    s, p = ctl.state, Pointer()
    scene = build_scene(s)
    px, py, _ = s.camera.project(scene.target, VP)
    out = p.press(0, px + 2, py - 1, False, s, scene, VP)
    assert out == [it.BeginDrag()] and p.mode is Mode.DRAG_TARGET
    ctl.apply_all(out)
    ctl.apply_all(p.move(px + 62, py - 41, s, VP))
    moved = s.camera.project(s.target * s.scale, VP)
    assert moved[0] == pytest.approx(px + 60, abs=1e-3) and moved[1] == pytest.approx(py - 40, abs=1e-3)
    ctl.tick(1 / 60)
    assert np.linalg.norm(s.effector_position - s.target) < s.solver.epsilon
    assert p.release(0, px + 62, py - 41) == [it.EndDrag()] and not p.active


def test_during_playback_a_press_where_the_target_was_just_drawn_grabs_it_and_pauses(ctl: Controller) -> None:
    # The target rides on the hand and moves every frame; a press aimed at it
    # arrives a few frames late and orbited the camera instead.
    s = ctl.state
    trail = TargetTrail()
    ctl.apply(it.SetPlaying(True))
    aimed = None
    for k in range(40):  # 40 frames at 60 fps, 0.67 s
        ctl.tick(1 / 60)
        scene = build_scene(s)
        px, py, _ = s.camera.project(scene.target, VP)
        trail.add(k / 60, float(px), float(py))
        if k == 25:
            aimed = (float(px), float(py))  # what the user saw and aimed at, 0.23 s before the press
    assert aimed is not None
    now = 39 / 60
    px, py, _ = s.camera.project(scene.target, VP)
    assert np.hypot(px - aimed[0], py - aimed[1]) > 20  # it has moved on since
    assert Pointer().press(0, *aimed, False, s, scene, VP) == []  # without the trail: an orbit
    p = Pointer()
    out = p.press(0, *aimed, False, s, scene, VP, trail.recent(now))
    assert out == [it.BeginDrag()] and p.mode is Mode.DRAG_TARGET
    ctl.apply_all(out)
    frame = s.frame_index
    assert not s.playing and np.array_equal(s.pose.values, s.motion[frame].values)  # type: ignore[index]
    start = s.target.copy()
    ctl.apply_all(p.move(aimed[0] + 40, aimed[1] - 30, s, VP))
    moved = s.camera.project(s.target * s.scale, VP)
    target_px = s.camera.project(start * s.scale, VP)
    assert moved[:2] == pytest.approx(target_px[:2] + [40, -30], abs=1e-3)  # no jump: it moves with the cursor
    for _ in range(10):
        ctl.tick(1 / 60)
    assert s.frame_index == frame  # paused on that frame, posed by IK
    assert np.linalg.norm(s.effector_position - s.target) < s.solver.epsilon
    # Long after, the trail no longer counts.
    assert trail.recent(now + 1.0) == []


def test_scrolling_while_dragging_moves_the_target_in_depth_under_the_cursor(ctl: Controller) -> None:
    s, p = ctl.state, Pointer()
    scene = build_scene(s)
    px, py, _ = s.camera.project(scene.target, VP)
    ctl.apply_all(p.press(0, px, py, False, s, scene, VP))
    ctl.apply_all(p.move(px + 30, py, s, VP))
    depth0 = float((s.target * s.scale - s.camera.eye) @ s.camera.forward)
    out = p.scroll(2.0, s, VP)
    assert len(out) == 1 and isinstance(out[0], it.SetTarget)
    ctl.apply_all(out)
    depth1 = float((s.target * s.scale - s.camera.eye) @ s.camera.forward)
    assert depth1 - depth0 == pytest.approx(2 * 0.05 * s.camera.distance, rel=1e-6)  # pushed away
    now = s.camera.project(s.target * s.scale, VP)
    assert now[0] == pytest.approx(px + 30, abs=1e-6) and now[1] == pytest.approx(
        py, abs=1e-6
    )  # still under the cursor


def test_clicking_a_bone_makes_it_the_effector(ctl: Controller) -> None:
    s, p = ctl.state, Pointer()
    scene = build_scene(s)
    i = s.skeleton.index("ltibia")
    row = int(np.flatnonzero(scene.capsule_bones == i)[0])
    mid = (scene.capsules[row, 0:3] + scene.capsules[row, 3:6]) / 2
    px, py, _ = s.camera.project(mid, VP)
    assert p.press(0, px, py, False, s, scene, VP) == []
    assert p.move(px + 1, py, s, VP) == []  # within the click slop
    out = p.release(0, px + 1, py)
    assert out == [it.SetEffector("ltibia")]


def test_dragging_empty_space_orbits_and_right_drag_pans(ctl: Controller) -> None:
    s, p = ctl.state, Pointer()
    scene = build_scene(s)
    x, y = VP.x + 20, VP.y + 20
    assert p.press(0, x, y, False, s, scene, VP) == []
    assert p.move(x + 30, y, s, VP) == [it.Orbit(30, 0)]
    assert p.move(x + 40, y + 5, s, VP) == [it.Orbit(10, 5)]
    assert p.release(0, x + 40, y + 5) == []  # an orbit is not a click
    assert p.press(1, x, y, False, s, scene, VP) == []
    assert p.move(x + 3, y + 4, s, VP) == [it.Pan(3, 4)]
    p.release(1, x, y)
    assert p.press(0, 10, 10, False, s, scene, VP) == []  # under the panel: not ours
    assert not p.active
    assert p.scroll(1.0, s, VP) == [it.Zoom(1.0)]
    assert p.scroll(0.0, s, VP) == []
    yaw = s.camera.yaw
    ctl.apply(it.Orbit(50, 0))
    assert s.camera.yaw != yaw


def test_home_returns_exactly_to_the_start_up_view_even_after_frame(ctl: Controller) -> None:
    s = ctl.state
    ctl.apply(it.FrameAll(home=True))  # what the window does once it knows its viewport
    start = (s.camera.center.copy(), s.camera.distance, s.camera.yaw, s.camera.pitch)
    ctl.apply_all([it.Orbit(220, -60), it.Pan(30, 10), it.Zoom(2)])
    ctl.apply(it.FrameAll())  # F frames from the orbited direction: not a new home
    assert (s.camera.yaw, s.camera.pitch) != start[2:]
    ctl.apply(it.ResetCamera())
    assert np.array_equal(s.camera.center, start[0])
    assert (s.camera.distance, s.camera.yaw, s.camera.pitch) == start[1:]


def test_keys() -> None:
    assert key_intents("q", ctrl=True, typing=False) == [it.Quit()]
    assert key_intents("q", ctrl=True, typing=True) == [it.Quit()]
    assert key_intents("space", ctrl=False, typing=False) == [it.TogglePlay()]
    assert key_intents("r", ctrl=False, typing=False) == [it.ResetPose()]
    assert key_intents("f", ctrl=False, typing=False) == [it.FrameAll()]
    assert key_intents("home", ctrl=False, typing=False) == [it.ResetCamera()]
    assert key_intents("r", ctrl=False, typing=True) == []  # typing in a text field
    assert key_intents("q", ctrl=False, typing=False) == []
    assert key_intents("f1", ctrl=False, typing=False) == [it.ToggleHelp()]
    assert key_intents("?", ctrl=False, typing=False) == [it.ToggleHelp()]
    assert key_intents("?", ctrl=False, typing=True) == []  # a question mark typed into a field
    assert key_intents("escape", ctrl=False, typing=False) == [it.ShowHelp(False)]


def test_the_help_lists_every_key_and_the_docs_table_is_the_same_list(ctl: Controller) -> None:
    cells = " ".join(f"{a} {b}" for a, b in CONTROLS)
    shown = {"space": "`Space`", "r": "`R`", "f": "`F`", "home": "`Home`", "f1": "`F1`", "?": "`?`"}
    shown |= {"escape": "`Esc`", "q": "`Ctrl+Q`", "left": "`Left`", "right": "`Right`", "up": "`Up`", "down": "`Down`"}
    for key, label in shown.items():
        assert key_intents(key, ctrl=key == "q", typing=False), key  # a key that does something ...
        assert label in cells, key  # ... is listed
    for key, label in {"left": "`Shift+Left`", "right": "`Shift+Right`"}.items():  # the Blender and MotionBuilder jumps
        assert key_intents(key, ctrl=False, typing=False, shift=True) != key_intents(key, ctrl=False, typing=False)
        assert label in cells, key
    page = (Path(__file__).resolve().parents[2] / "docs" / "viewer.md").read_text(encoding="utf-8")
    section = page[page.index("## Mouse and keyboard") :]
    table = section[section.index("| Input | Action |") :]
    table = table[: table.index("\n\n") + 1]
    assert table == controls_markdown(), "regenerate it: python -m ik_viewer.viewer.interaction"
    assert not ctl.state.show_help
    ctl.apply(it.ToggleHelp())
    assert ctl.state.show_help
    ctl.apply(it.ShowHelp(False))
    assert not ctl.state.show_help


def test_quit_intent(ctl: Controller) -> None:
    ctl.apply(it.Quit())
    assert ctl.state.quit_requested


# -- --dump-state ----------------------------------------------------------------------------
def test_dump_state_json(ctl: Controller, tmp_path: Path) -> None:
    ctl.apply(it.SetLock("rhumerus", "rz", True))
    ctl.apply(it.SetLock("rhumerus", "rx", True))
    drag_target_by(ctl, np.array([0.5, 1.0, 0.5]))
    data = state_json(ctl.state, VP, [5.0, 7.0, 6.0])
    path = tmp_path / "state.json"
    write_state(path, data)
    got = json.loads(path.read_text())
    assert set(got) == {
        "skeleton",
        "end_bone",
        "start_bone",
        "target",
        "target_screen",
        "effector",
        "converged",
        "locked",
        "pose",
        "frame_ms_median",
        "undo_depth",
    }
    assert got["undo_depth"] == 3  # two lock toggles and one drag
    s = ctl.state
    assert got["skeleton"] == str(default_skeleton_path())
    assert (got["end_bone"], got["start_bone"]) == ("rfingers", "lowerback")
    assert got["locked"] == {"rhumerus": ["rx", "rz"]}  # in the bone's DOF order
    assert got["converged"] is True
    assert np.allclose(got["effector"], got["target"], atol=s.solver.epsilon)
    px = s.camera.project(np.array(got["target"]) * s.scale, VP)
    assert got["target_screen"] == pytest.approx([px[0], px[1]])
    assert got["frame_ms_median"] == 6.0
    rx = got["pose"]["rhumerus"]["rx"]
    assert rx == pytest.approx(math.degrees(s.pose.values[s.skeleton.dof_index("rhumerus", "rx")]))


def test_frame_times_keep_the_last_frames_in_constant_memory() -> None:
    from ik_viewer.viewer.timing import FrameTimes

    f = FrameTimes(4)
    assert len(f) == 0 and f.values().size == 0
    for ms in range(1, 8):
        f.append(float(ms))
    assert len(f) == 4 and list(f.values()) == [4.0, 5.0, 6.0, 7.0]
    assert f[-1] == 7.0 and f[0] == 4.0 and float(np.median(f)) == 5.5
    with pytest.raises(IndexError):
        f[4]
    f.clear()
    assert len(f) == 0


# -- dispatch ---------------------------------------------------------------------------------
def test_every_intent_has_one_area_that_applies_it() -> None:
    """Each intent type is a case of one area's ``apply`` (or of the controller's own ``match``: undo
    and gestures), read from the code; and an area given another area's intent leaves it alone."""
    import ast
    import inspect
    import textwrap
    import typing

    from ik_viewer.viewer.controller import AREAS, Controller

    def cases(function: typing.Any) -> list[str]:
        tree = ast.parse(textwrap.dedent(inspect.getsource(function)))
        out = []
        for node in ast.walk(tree):
            for pattern in ast.walk(node) if isinstance(node, ast.match_case) else ():
                if isinstance(pattern, ast.MatchClass) and isinstance(pattern.cls, ast.Attribute):
                    out.append(pattern.cls.attr)
        return out

    handled = [name for area in AREAS for name in cases(area)] + cases(Controller._apply)
    assert sorted(handled) == sorted(k.__name__ for k in typing.get_args(it.Intent))  # each once

    ctl = Controller(build_state(load_asf(default_skeleton_path()), "x.asf"), VP)
    before = state_json(ctl.state, VP, [])
    for area in AREAS:
        for intent in (it.Undo(), it.EndDrag()):
            assert area(ctl, intent) is False
    assert state_json(ctl.state, VP, []) == before
    ctl.apply(it.Quit())
    assert ctl.state.quit_requested and ctl.state.error is None


# -- one writer ------------------------------------------------------------------------------
def test_only_the_controller_writes_viewer_state() -> None:
    """No viewer module but the controller assigns a ViewerState field or mutates one in place
    (``state.x = ...``, ``state.x += ...``, ``state.x.append(...)``): the others send intents."""
    import ast
    import dataclasses

    from ik_viewer.viewer.state import ViewerState

    fields = {f.name for f in dataclasses.fields(ViewerState)}
    mutators = {"append", "clear", "update", "pop", "setdefault", "add", "discard", "remove", "extend"}

    def state_field(node: ast.AST) -> str | None:
        """``"x"`` for ``<...state>.x``, else None."""
        if isinstance(node, ast.Attribute) and node.attr in fields:
            base = node.value
            name = base.id if isinstance(base, ast.Name) else base.attr if isinstance(base, ast.Attribute) else ""
            if name.endswith("state"):
                return node.attr
        return None

    viewer = Path(__file__).resolve().parents[2] / "ik_viewer" / "viewer"
    writes = []
    for path in sorted(viewer.rglob("*.py")):
        if path.name in ("controller.py", "state.py") or "controller" in path.relative_to(viewer).parts[:-1]:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            targets: list[ast.AST] = []
            if isinstance(node, ast.Assign):
                targets = list(node.targets)
            elif isinstance(node, ast.AugAssign | ast.AnnAssign):
                targets = [node.target]
            elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in mutators:
                targets = [node.func.value]
            for t in targets:
                if (f := state_field(t)) is not None:
                    writes.append(f"{path.name}:{node.lineno} writes state.{f}")
    assert writes == []
    # The check sees the kind of write it forbids.
    sample = ast.parse("state.frame_ms.append(1.0)\nself.controller.state.error = 'x'\n")
    calls = [n.func.value for n in ast.walk(sample) if isinstance(n, ast.Call)]  # type: ignore[attr-defined]
    assert [state_field(c) for c in calls] == ["frame_ms"]
    assign = next(n for n in ast.walk(sample) if isinstance(n, ast.Assign))
    assert state_field(assign.targets[0]) == "error"
