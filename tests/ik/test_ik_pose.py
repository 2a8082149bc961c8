"""Posing targets (issue #9): orientation targets, pole targets and per-DOF stiffness.

Random goals are *reachable*: the targets are read off a random pose of the
chain within its limits, so one pose meets them all. Held-out skeleton for
the "done when" checks: CMU subject 11 (``cmu_11/11.asf``), which none of the
defaults were tuned on.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from cli_run import run
from samples import humanoid, sample

from ik_viewer import IKSettings, Pose, build_chain, load_asf, solve_ik
from ik_viewer.errors import ChainError, IKViewerError
from ik_viewer.formats.amc import load_amc
from ik_viewer.ik import solve_ik_batch
from ik_viewer.ik.pose_tasks import swivel, swivel_angle
from ik_viewer.ik.stiffness import default_stiffness, faded, faded_scales, inverse_stiffness, spine_bones
from ik_viewer.model.fk import bone_frames

SKEL = humanoid()
METHODS = ("dls", "pinv", "sdls")
ARM = ("rhand", "rclavicle")  # effector, start: 9 DOFs, limited


def random_chain_pose(skel, eff, start, rng, base=None):
    chain = build_chain(skel, [eff], start)
    lo = np.maximum(skel.lower_limits()[chain.dofs], -math.pi)
    hi = np.minimum(skel.upper_limits()[chain.dofs], math.pi)
    v = (skel.rest_pose().values if base is None else base).copy()
    v[chain.dofs] = rng.uniform(lo, hi)
    return v


def frame_of(skel, values, bone):
    """``(end point, frame G_b·C_b)`` of a bone."""
    i = skel.index(bone)
    fr = bone_frames(skel, values)
    return fr.end_world[i], fr.G_world_bone[i] @ skel.bones[i].C_world_axis


def pole_for(skel, values, eff, bone, rng):
    """A pole in the plane of the pose's elbow, on its side: met by that pose."""
    i, par = skel.index(bone), skel.bones[skel.index(bone)].parent
    fr = bone_frames(skel, values)
    t, s, e = fr.end_world[skel.index(eff)], fr.start_world[par], fr.start_world[i]
    u = (t - s) / np.linalg.norm(t - s)
    off = (e - s) - ((e - s) @ u) * u
    return e + 0.5 * np.linalg.norm(t - s) * off / np.linalg.norm(off) + u * rng.uniform(-2.0, 2.0)


def elbow_swivel_deg(skel, values, eff_target, bone, pole):
    par = skel.bones[skel.index(bone)].parent
    fr = bone_frames(skel, values)
    phi = swivel_angle(fr.start_world[par], eff_target, pole, fr.start_world[skel.index(bone)])
    return math.degrees(phi)


# --------------------------------------------------------------------------- orientation


@pytest.mark.parametrize("method", METHODS)
def test_orientation_and_position_met_on_random_reachable_goals(method):
    """From the rest pose, with limits and a lock, thorax to hand (11 free DOFs for 6 rows)."""
    rng = np.random.default_rng(1)
    eff, start = ARM
    locked = {"rclavicle": ("ry",)}
    met = 0
    for _ in range(10):
        goal = random_chain_pose(SKEL, eff, start, rng)
        goal[SKEL.dof_index("rclavicle", "ry")] = 0.0  # the locked DOF keeps its start value
        t, R = frame_of(SKEL, goal, eff)
        r = solve_ik(
            SKEL, SKEL.rest_pose(), {eff: t}, orientations={eff: R}, start="thorax", locked=locked, method=method
        )
        assert r.pose.values[SKEL.dof_index("rclavicle", "ry")] == 0.0
        lo, hi = SKEL.lower_limits(), SKEL.upper_limits()
        assert np.all(r.pose.values >= np.minimum(lo, 0.0) - 1e-12) and np.all(
            r.pose.values <= np.maximum(hi, 0) + 1e-12
        )
        met += r.converged and math.degrees(r.orientation_errors[eff]) < 0.5 and math.dist(r.positions[eff], t) < 1e-3
    assert met >= MIN_ORIENTATIONS_MET[method], met


#: Measured on these seeds (10 goals; the lock leaves 11 DOFs, several at limits).
MIN_ORIENTATIONS_MET = {"dls": 9, "pinv": 9, "sdls": 8}


def test_orientation_alone_and_on_several_effectors():
    rng = np.random.default_rng(2)
    goal = random_chain_pose(SKEL, "rhand", "rclavicle", rng)
    goal = random_chain_pose(SKEL, "lhand", "lclavicle", rng, goal)
    tr, Rr = frame_of(SKEL, goal, "rhand")
    _, Rl = frame_of(SKEL, goal, "lhand")
    alone = solve_ik(SKEL, SKEL.rest_pose(), {}, orientations={"rhand": Rr}, start="rclavicle")
    assert alone.converged and math.degrees(alone.orientation_errors["rhand"]) < 0.05
    both = solve_ik(SKEL, SKEL.rest_pose(), {"rhand": tr}, orientations={"rhand": Rr, "lhand": Rl}, start="thorax")
    assert both.converged, both.reason
    assert max(both.orientation_errors.values()) < math.radians(0.5) and math.dist(both.positions["rhand"], tr) < 1e-3


def test_float_and_numpy_backends_agree_with_an_orientation():
    rng = np.random.default_rng(3)
    goal = random_chain_pose(SKEL, *ARM, rng)
    t, R = frame_of(SKEL, goal, "rhand")
    a, b = (
        solve_ik(SKEL, SKEL.rest_pose(), {"rhand": t}, orientations={"rhand": R}, start="lowerback", backend=k)
        for k in ("float", "python")
    )
    assert (a.iterations, a.reason) == (b.iterations, b.reason)
    assert np.abs(a.pose.values - b.pose.values).max() < 1e-8


def test_orientation_must_be_a_rotation():
    with pytest.raises(IKViewerError, match="not a rotation"):
        solve_ik(SKEL, SKEL.rest_pose(), {}, orientations={"rhand": np.diag([1.0, 1.0, -1.0])})
    with pytest.raises(IKViewerError, match="3x3"):
        solve_ik(SKEL, SKEL.rest_pose(), {}, orientations={"rhand": [1.0, 0.0]})


# --------------------------------------------------------------------------- poles


def test_swivel_gradient_matches_finite_differences():
    rng = np.random.default_rng(4)
    for _ in range(20):
        s, t, c, e = (rng.normal(size=3) * 5 for _ in range(4))
        sw = swivel(s, t, c, e)
        assert sw is not None
        h = 1e-6
        for which, grad in (("e", sw.grad_e), ("s", sw.grad_s)):
            fd = []
            for i in range(3):
                d = np.zeros(3)
                d[i] = h
                args_up = (s + d, t, c, e) if which == "s" else (s, t, c, e + d)
                args_dn = (s - d, t, c, e) if which == "s" else (s, t, c, e - d)
                fd.append(math.remainder(swivel_angle(*args_up) - swivel_angle(*args_dn), math.tau) / (2 * h))
            np.testing.assert_allclose(grad, fd, rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("method", METHODS)
def test_pole_and_position_met_on_random_reachable_goals(method):
    """With limits and a lock. Joint limits can trap the swivel short of the plane on
    the way there; the solver then turns the arm onto the plane from a swivel-aware
    seed and solves again. The effector's target is always met."""
    rng = np.random.default_rng(5)
    eff, start = ARM
    locked = {"rhand": ()}
    met = 0
    for _ in range(10):
        goal = random_chain_pose(SKEL, eff, start, rng)
        goal[SKEL.bone("rhand").dof_slice] = 0.0
        t = frame_of(SKEL, goal, eff)[0]
        c = pole_for(SKEL, goal, eff, "rradius", rng)
        q0 = random_chain_pose(SKEL, eff, start, rng)  # bent: pinv cannot leave the straight rest arm
        q0[SKEL.bone("rhand").dof_slice] = 0.0
        r = solve_ik(SKEL, q0, {eff: t}, poles={"rradius": c}, start=start, locked=locked, method=method)
        assert r.converged and math.dist(r.positions[eff], t) < 1e-3  # never at the target's cost
        assert np.all(r.pose.values[SKEL.bone("rhand").dof_slice] == 0.0)
        met += abs(elbow_swivel_deg(SKEL, r.pose.values, t, "rradius", c)) < 2.0
        swivel_deg = abs(elbow_swivel_deg(SKEL, r.pose.values, t, "rradius", c))
        assert math.degrees(r.pole_errors["rradius"]) == pytest.approx(swivel_deg, abs=1e-6)
    assert met >= MIN_POLES_MET[method], met


#: Measured on these seeds (10 goals): 10 on every method (8, 7 and 9 before the swivel-aware seed).
MIN_POLES_MET = {"dls": 10, "pinv": 10, "sdls": 10}


def test_an_unreachable_pole_never_costs_the_target():
    """A knee cannot bend forwards: the foot still reaches its target."""
    pose = SKEL.rest_pose().values
    t = frame_of(SKEL, random_chain_pose(SKEL, "rfoot", "rfemur", np.random.default_rng(6)), "rfoot")[0]
    knee = bone_frames(SKEL, pose).start_world[SKEL.index("rtibia")]
    r = solve_ik(SKEL, pose, {"rfoot": t}, poles={"rtibia": knee + (0.0, 0.0, 30.0)}, start="rfemur")
    assert r.converged and math.dist(r.positions["rfoot"], t) < 1e-3


def test_pole_sweep_turns_the_elbow_smoothly():
    """The pole goes 360° around the shoulder-target axis in 10° steps, warm started:
    the elbow follows within 2° each step and never jumps (limits off: a full turn
    of the swivel is then possible)."""
    eff, start, bone = "rradius", "rhumerus", "rradius"
    pose = random_chain_pose(SKEL, eff, start, np.random.default_rng(7))
    fr = bone_frames(SKEL, pose)
    par = SKEL.bones[SKEL.index(bone)].parent
    t, s = fr.end_world[SKEL.index(eff)], fr.start_world[par]
    u = (t - s) / np.linalg.norm(t - s)
    a = np.cross(u, [0.0, 0.0, 1.0])
    a /= np.linalg.norm(a)
    b = np.cross(u, a)
    centre = 0.5 * (s + t)
    elbows = []
    for deg in range(0, 361, 10):
        x = math.radians(deg)
        c = centre + 10.0 * (math.cos(x) * a + math.sin(x) * b)
        r = solve_ik(SKEL, pose, {eff: t}, poles={bone: c}, start=start, limits=False)
        assert r.converged and math.dist(r.positions[eff], t) < 1e-3
        assert abs(elbow_swivel_deg(SKEL, r.pose.values, t, bone, c)) < 2.0, deg
        pose = r.pose.values
        elbows.append(bone_frames(SKEL, pose).start_world[SKEL.index(bone)])
    steps = np.linalg.norm(np.diff(np.array(elbows), axis=0), axis=1)
    radius = np.linalg.norm((elbows[0] - s) - ((elbows[0] - s) @ u) * u)
    assert steps.max() < 2.0 * radius * math.sin(math.radians(10.0)), steps.max()  # ~10° of arc, no flip


def test_pole_needs_a_moving_joint_and_a_target_below():
    with pytest.raises(ChainError, match="moved by the chain"):
        solve_ik(SKEL, SKEL.rest_pose(), {"rhand": (0, 0, 0)}, poles={"rradius": (0, 0, 0)}, start="rradius")
    with pytest.raises(ChainError, match="position target"):
        R = SKEL.bone("rhand").C_world_axis  # an orientation alone puts the arm in the chain
        solve_ik(SKEL, SKEL.rest_pose(), {}, orientations={"rhand": R}, poles={"rradius": (0, 0, 0)}, start="thorax")


# --------------------------------------------------------------------------- stiffness


def test_spine_bones_by_name_and_by_hierarchy():
    assert spine_bones(SKEL) == ("lowerback", "upperback", "thorax", "lowerneck", "upperneck")
    endorphin = load_asf(sample("endorphin/skeleton.asf"))
    assert set(spine_bones(endorphin)) == {"LowerSpineJoint", "MiddleSpineJoint", "UpperSpineJoint"}
    assert default_stiffness(SKEL, 1.0) == {}


def test_a_stiff_dof_moves_less():
    rng = np.random.default_rng(8)
    t = frame_of(SKEL, random_chain_pose(SKEL, "rhand", "lowerback", rng), "rhand")[0]
    moved = {}
    for k in (1.0, 100.0):
        r = solve_ik(SKEL, SKEL.rest_pose(), {"rhand": t}, start="lowerback", stiffness={"rhumerus": k})
        assert r.converged
        moved[k] = np.abs(r.pose.values[SKEL.bone("rhumerus").dof_slice]).max()
    assert moved[100.0] < 0.5 * moved[1.0]


def drag_needing_the_spine(skel, seed, n=60):
    """A smooth path of the fingers' targets (~0.1 units a step) read off poses that move the
    spine too; each step solved warm from the last: ``[(start pose, target, result)]``."""
    rng = np.random.default_rng(seed)
    a, b = (random_chain_pose(skel, "rfingers", "lowerback", rng) for _ in range(2))
    pose, out = a, []
    for k in range(n):
        s = 0.5 - 0.5 * math.cos(math.pi * k / (n - 1))
        t = frame_of(skel, (1 - s) * a + s * b, "rfingers")[0]
        r = solve_ik(skel, pose, {"rfingers": t}, start="lowerback", restarts=0, backend="python")
        out.append((pose, t, r))
        pose = r.pose.values
    return out


@pytest.mark.parametrize("seed", [0, 2])
def test_a_drag_that_needs_the_spine_takes_a_few_iterations_a_step_and_lanes_agree(seed):
    """Each step is a small move: where the arm is at its limits the weighted solve moves
    the stiff spine at once (no arm creeping along its limits first), so a step costs a few
    iterations; the batched lanes solve each step as it is solved alone."""
    steps = drag_needing_the_spine(SKEL, seed)
    assert all(r.converged for _, _, r in steps)
    assert max(r.iterations for _, _, r in steps) <= 4
    assert np.mean([r.iterations for _, _, r in steps]) < 2.5
    starts = np.array([q for q, _, _ in steps])
    batch = solve_ik_batch(SKEL, starts, {"rfingers": np.array([t for _, t, _ in steps])}, start="lowerback")
    for (_, _, alone), lane in zip(steps, batch, strict=True):
        assert (lane.iterations, lane.reason) == (alone.iterations, alone.reason)
        assert np.abs(lane.pose.values - alone.pose.values).max() < 1e-8


def reach_problems(n=60):
    """Reach solves from the rest pose, ``lowerback`` -> ``rfingers`` (as in ``bench_ik.py``):
    targets read off random poses of the whole chain, so most of them need the spine."""
    rng = np.random.default_rng(2024)
    return [frame_of(SKEL, random_chain_pose(SKEL, "rfingers", "lowerback", rng), "rfingers")[0] for _ in range(n)]


def test_stiffness_is_one_weighted_solve(monkeypatch):
    """One run of the loop per solve and per batch (no arm-first attempt, no hand-over),
    and the stiff spine still moves less than with spine_stiffness=1."""
    import ik_viewer.ik.attempts as solver

    runs = []
    inner = solver.iterate

    def counted(*args, **kwargs):
        runs.append(args[0])
        return inner(*args, **kwargs)

    monkeypatch.setattr(solver, "iterate", counted)
    targets = reach_problems(8)
    spine = [j for b in ("lowerback", "upperback", "thorax") for j in range(SKEL.n_dofs)[SKEL.bone(b).dof_slice]]
    moved = {}
    for k in (1.0, IKSettings().spine_stiffness):
        total = 0.0
        for t in targets:
            runs.clear()
            r = solve_ik(SKEL, SKEL.rest_pose(), {"rfingers": t}, start="lowerback", restarts=0, spine_stiffness=k)
            assert r.converged and len(runs) == 1
            total += np.abs(r.pose.values[spine] - SKEL.rest_pose().values[spine]).sum()
        moved[k] = total
    assert moved[IKSettings().spine_stiffness] < 0.5 * moved[1.0]
    runs.clear()
    solve_ik_batch(SKEL, np.tile(SKEL.rest_pose().values, (8, 1)), {"rfingers": np.array(targets)}, start="lowerback")
    assert len(runs) == 1


def test_a_long_move_fades_the_stiffness_once_per_solve():
    chain = build_chain(SKEL, ["rfingers"], "lowerback")
    winv = inverse_stiffness(chain, 100.0, None)
    reach = max(chain.reach)
    k = 1.0 / winv
    assert np.array_equal(faded(winv, 0.3 * reach, reach), winv)  # up to 0.3 of the reach: the full k
    long = faded(winv, 0.6 * reach, reach)
    np.testing.assert_allclose(1.0 / long, 1.0 + (k - 1.0) * 0.25, rtol=1e-12)  # (0.3/0.6)²
    lanes = faded(winv, np.array([0.1, 0.6, 1.2]) * reach, reach)
    assert lanes.shape == (3, winv.size) and np.array_equal(lanes[1], long)  # lanes: each its own, bit for bit
    assert np.array_equal(np.array(faded_scales(winv, 0.6 * reach, reach)), np.sqrt(long))  # the float backend's
    assert faded(None, 1.0, reach) is None


def test_a_reach_with_the_stiff_spine_takes_no_more_iterations_than_without():
    """The issue's cost: the default reach solve costs at most 1.15x the same solve with
    spine_stiffness=1 (here in iterations, which do not depend on the machine's load; the arm-first
    attempt and its hand-over took 9 against 4.8)."""
    targets = reach_problems()
    iterations = {}
    for k in (1.0, IKSettings().spine_stiffness):
        rest = SKEL.rest_pose()
        results = [solve_ik(SKEL, rest, {"rfingers": t}, start="lowerback", spine_stiffness=k) for t in targets]
        assert all(r.converged for r in results)
        iterations[k] = np.mean([r.iterations for r in results])
    assert iterations[IKSettings().spine_stiffness] <= 1.15 * iterations[1.0], iterations


def raised_hand_spine_deg(skel, motion, frames, settings=None):
    """Largest spine DOF change over the frames when the hand is raised by 6 units (start lowerback)."""
    spine = [
        j for b in ("lowerback", "upperback", "thorax") for j in range(*skel.bone(b).dof_slice.indices(skel.n_dofs))
    ]
    worst, missed = 0.0, 0
    for f in frames:
        pose = motion.values[f]
        t = bone_frames(skel, pose).end_world[skel.index("rhand")] + (0.0, 6.0, 0.0)
        r = solve_ik(skel, Pose(pose), {"rhand": t}, start="lowerback", settings=settings)
        missed += not r.converged
        worst = max(worst, math.degrees(np.abs(r.pose.values[spine] - pose[spine]).max()))
    return worst, missed


@pytest.mark.slow
def test_raised_hand_of_a_cmu_run_leaves_the_spine_within_5_degrees():
    skel = load_asf(sample("nctu_hw3/skeleton.asf"))
    motion = load_amc(sample("nctu_hw2/running.amc"), skel)
    worst, missed = raised_hand_spine_deg(skel, motion, range(len(motion)))
    assert missed == 0 and worst <= 5.0, (worst, missed)
    before, _ = raised_hand_spine_deg(skel, motion, range(0, len(motion), 10), IKSettings(spine_stiffness=1.0))
    assert before > 10.0  # without stiffness the torso folds (the 19°)


# --------------------------------------------------------------------------- done when, held-out CMU skeleton


def held_out():
    asf, amc = sample("cmu_11/11.asf"), sample("cmu_11/11_01.amc")
    skel = load_asf(asf)
    return asf, amc, skel, load_amc(amc, skel)


def euler_xyz_deg(R):
    """XYZ Euler degrees about the world axes, x first: ``R = Rz·Ry·Rx``."""
    return np.degrees([math.atan2(R[2, 1], R[2, 2]), math.asin(-R[2, 0]), math.atan2(R[1, 0], R[0, 0])])


def solve_json(capsys, *argv):  # type: ignore[no-untyped-def]
    """The JSON that ``ik-viewer ARGV...`` prints, run in this process; it must succeed."""
    code, out, err = run(capsys, *argv)
    assert code == 0, err
    return json.loads(out)


def held_out_arm_goals(seed: int = 0):  # type: ignore[no-untyped-def]
    """Twenty random reachable poses of the held-out skeleton's right arm (:data:`ARM`) at random frames of
    its clip: ``(skeleton, goal pose values, rng, argv)`` each, ``argv`` the ``solve`` command line from that
    frame, up to the goal's flags."""
    asf, amc, skel, motion = held_out()
    eff, start = ARM
    rng = np.random.default_rng(seed)
    for _ in range(20):
        frame = int(rng.integers(1, len(motion) + 1))
        goal = random_chain_pose(skel, eff, start, rng, motion.values[frame - 1])
        yield skel, goal, rng, ["solve", asf, "--amc", amc, "--frame", frame, "--start", start, "--json"]


@pytest.mark.slow
def test_done_solve_orient_meets_position_and_orientation(capsys):
    eff = ARM[0]
    met = 0
    for skel, goal, _, argv in held_out_arm_goals():
        t, R = frame_of(skel, goal, eff)
        out = solve_json(capsys, *argv, "--target", eff, *t, "--orient", eff, *euler_xyz_deg(R))
        e = out["effectors"][eff]
        met += out["converged"] and e["orientation_error_deg"] < 0.5 and math.dist(e["position"], t) < 1e-3
    assert met >= 19, met


@pytest.mark.slow
def test_done_solve_pole_puts_the_elbow_in_the_plane(capsys):
    eff = ARM[0]
    met = 0
    for skel, goal, rng, argv in held_out_arm_goals():
        t = frame_of(skel, goal, eff)[0]
        c = pole_for(skel, goal, eff, "rradius", rng)
        out = solve_json(capsys, *argv, "--target", eff, *t, "--pole", "rradius", *c)
        values = skel.pose_from_dict(out["pose"]).values
        met += out["converged"] and abs(elbow_swivel_deg(skel, values, t, "rradius", c)) < 2.0
    assert met >= 19, met


@pytest.mark.slow
def test_done_raised_hand_leaves_the_spine_within_5_degrees():
    _, _, skel, motion = held_out()
    worst, missed = raised_hand_spine_deg(skel, motion, range(0, len(motion), 5))
    assert missed == 0 and worst <= 5.0, (worst, missed)
