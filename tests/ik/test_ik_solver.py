"""solve_ik behaviour: reachable and unreachable targets, limits, locks, methods,
several effectors, results, and the original demo."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from samples import REAL_SKELETONS, asf_text, humanoid, sample

from ik_viewer import (
    BoneNameError,
    ChainError,
    IKSettings,
    IKViewerError,
    Pose,
    SettingsError,
    build_chain,
    forward_kinematics,
    load_amc,
    load_asf,
    solve_ik,
)
from ik_viewer.ik import REASONS

EPS = 1e-3


def random_chain_pose(skel, chain, rng, base=None):
    """The chain's DOFs uniform within their limits (±π where unlimited)."""
    v = (skel.rest_pose() if base is None else base).values.copy()
    lo = np.maximum(skel.lower_limits()[chain.dofs], -math.pi)
    hi = np.minimum(skel.upper_limits()[chain.dofs], math.pi)
    v[chain.dofs] = rng.uniform(lo, hi)
    return Pose(v)


def end_of(skel, pose, bone):
    return forward_kinematics(skel, pose)[skel.index(bone)]


def leaf_effectors(skel):
    return [b.name for b in skel.bones if not skel.children(b.index) and len(skel.ancestors(b.index)) > 3]


def assert_within_limits(skel, before, after, tol=1e-12):
    """Every DOF ends inside its ASF limits, or no further outside than it started."""
    lo, hi = skel.lower_limits(), skel.upper_limits()
    lo_eff, hi_eff = np.minimum(lo, before), np.maximum(hi, before)
    bad = (after < lo_eff - tol) | (after > hi_eff + tol)
    assert not bad.any(), [skel.bones[0].name, np.flatnonzero(bad)]


@pytest.fixture(scope="module")
def cmu():
    return load_asf(sample("cmu_07/07-walk.asf"))


# --------------------------------------------------------------------------- reachable


@pytest.mark.parametrize("asf", REAL_SKELETONS)
def test_reachable_targets_on_every_real_skeleton(asf):
    """FK of random in-limit poses, solved from the rest pose, every leaf effector,
    from the root and from a bone half-way up."""
    skel = load_asf(sample(asf))
    rng = np.random.default_rng(2024)
    rest = skel.rest_pose()
    solved = 0
    for eff in leaf_effectors(skel):
        anc = skel.ancestors(skel.index(eff))
        for start in (None, skel.bones[anc[len(anc) // 2]].name):
            chain = build_chain(skel, [eff], start)
            for _ in range(4):
                target = end_of(skel, random_chain_pose(skel, chain, rng), eff)
                r = solve_ik(skel, rest, {eff: target}, start=start)
                assert r.converged, (eff, start, r.reason, r.error)
                assert r.reason == "converged" and r.error < EPS
                assert np.linalg.norm(end_of(skel, r.pose, eff) - target) < EPS
                assert_within_limits(skel, rest.values, r.pose.values)
                solved += 1
    assert solved >= 24


def test_full_body_five_effectors(cmu):
    names = ["lhand", "rhand", "lfoot", "rfoot", "head"]
    chain = build_chain(cmu, names)
    rng = np.random.default_rng(1)
    rest = cmu.rest_pose()
    for _ in range(10):
        v = random_chain_pose(cmu, chain, rng).values.copy()
        v[3:6] = rng.uniform(-0.5, 0.5, 3)  # root rotation within ±30°
        p = forward_kinematics(cmu, Pose(v))
        targets = {n: p[cmu.index(n)] for n in names}
        r = solve_ik(cmu, rest, targets)
        assert r.converged, r.reason
        q = forward_kinematics(cmu, r.pose)
        for n in names:
            assert np.linalg.norm(q[cmu.index(n)] - targets[n]) < EPS
            assert math.dist(r.positions[n], targets[n]) < EPS
        assert_within_limits(cmu, rest.values, r.pose.values)


@pytest.mark.parametrize("method", ["pinv", "sdls"])
def test_other_methods_reach_targets(cmu, method):
    chain = build_chain(cmu, ["rfingers"], "lowerback")
    rng = np.random.default_rng(4)
    start = random_chain_pose(cmu, chain, rng)  # not the (singular) straight-arm rest pose
    ok = 0
    for _ in range(20):
        target = end_of(cmu, random_chain_pose(cmu, chain, rng), "rfingers")
        r = solve_ik(cmu, start, {"rfingers": target}, start="lowerback", method=method)
        assert r.error <= r.initial_error
        ok += r.converged
    assert ok >= 18, f"{method}: {ok}/20 converged"


def test_backends_give_the_same_solve(cmu):
    """The float and numpy evaluators run the same algorithm (pinv: numpy loop for both)."""
    rng = np.random.default_rng(8)
    chain = build_chain(cmu, ["lfingers"], "lowerback")
    pose = random_chain_pose(cmu, chain, rng)
    target = end_of(cmu, random_chain_pose(cmu, chain, rng), "lfingers")
    a = solve_ik(cmu, pose, {"lfingers": target}, start="lowerback", method="pinv", backend="python")
    b = solve_ik(cmu, pose, {"lfingers": target}, start="lowerback", method="pinv", backend="numpy")
    assert a.iterations == b.iterations and a.reason == b.reason
    np.testing.assert_allclose(a.pose.values, b.pose.values, atol=1e-8)
    c = solve_ik(cmu, pose, {"lfingers": target}, start="lowerback", backend="numpy")  # dls, numpy loop
    d = solve_ik(cmu, pose, {"lfingers": target}, start="lowerback", backend="python")  # dls, float loop
    assert c.converged and d.converged
    assert c.iterations == d.iterations
    np.testing.assert_allclose(c.pose.values, d.pose.values, atol=1e-8)


# --------------------------------------------------------------------------- the original demo


def test_original_demo_parity():
    """nctu_hw3 + IK.amc, lowerback -> rfingers, pinv, step 0.1, epsilon 0.005, no limits:
    the original (with exact axes) converged in 71 iterations."""
    skel = load_asf(sample("nctu_hw3/skeleton.asf"))
    pose = load_amc(sample("nctu_hw3/IK.amc"), skel)[0]
    np.testing.assert_allclose(end_of(skel, pose, "rfingers") * 0.2, (-1.093, 2.8104, -2.5997), atol=1e-4)
    target = np.array([-0.0692501, 3.85358, -1.63441]) / 0.2
    r = solve_ik(
        skel,
        pose,
        {"rfingers": target},
        start="lowerback",
        method="pinv",
        step=0.1,
        epsilon=0.005,
        max_iterations=1000,
        limits=False,
    )
    assert r.converged and r.reason == "converged"
    assert abs(r.iterations - 71) <= 2, r.iterations
    assert r.error < 0.005
    # linear convergence at rate 1 - step, as the original's fixed step gives
    ratios = np.array(r.history[1:]) / np.array(r.history[:-1])
    assert np.all(np.abs(ratios - 0.9) < 0.02)


# --------------------------------------------------------------------------- unreachable


@pytest.mark.parametrize("method", ["dls", "pinv", "sdls"])
@pytest.mark.parametrize("limits", [True, False])
def test_unreachable_target_settles_without_oscillating(cmu, method, limits):
    chain = build_chain(cmu, ["rfingers"], "rclavicle")
    pivot = forward_kinematics(cmu, cmu.rest_pose())[cmu.index("thorax")]
    pose = random_chain_pose(cmu, chain, np.random.default_rng(2))
    target = pivot + np.array([1.0, 0.3, 0.8]) / np.linalg.norm([1.0, 0.3, 0.8]) * 3 * chain.reach[0]
    r = solve_ik(cmu, pose, {"rfingers": target}, start="rclavicle", method=method, limits=limits)
    assert not r.converged and r.reason in ("stalled", "max_iterations", "singular")
    assert np.all(np.isfinite(r.pose.values))
    assert r.error <= r.initial_error
    hist = np.array(r.history)
    assert np.all(np.diff(hist) <= 1e-12), "the error went up: oscillation"
    if not limits and method != "pinv":
        # stretched straight at it: the distance left is what the chain cannot cover
        assert r.error == pytest.approx(math.dist(pivot, target) - chain.reach[0], rel=0.02)
    # settled: solving again from the result barely moves anything
    again = solve_ik(cmu, r.pose, {"rfingers": target}, start="rclavicle", method=method, limits=limits)
    assert again.error <= r.error
    assert r.error - again.error < 1e-2 * r.error


@pytest.mark.parametrize("backend", ["python", "numpy"])
@pytest.mark.parametrize("scale", [100, 1000])
def test_far_target_stretches_the_chain_straight(backend, scale):
    """A target 100 or 1000 reaches away: the solver keeps going until the arm is
    straight, so the error left is the distance the chain cannot cover (it used
    to stop while progress per iteration was still 1e-3 of the error)."""
    skel = humanoid()
    chain = build_chain(skel, ["rfingers"])
    reach = chain.reach[0]
    base = forward_kinematics(skel, skel.rest_pose())[0]  # the root: the chain's pivot
    for direction in ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.3, -0.5, 0.8]):
        target = base + np.array(direction) / np.linalg.norm(direction) * scale * reach
        floor = math.dist(target, base) - reach
        r = solve_ik(skel, skel.rest_pose(), {"rfingers": target}, limits=False, backend=backend)
        assert r.reason == "stalled" and r.restarts == 0
        assert floor <= r.error < floor + 0.01 * reach, (direction, r.error - floor, r.iterations)
        assert np.all(np.diff((r.initial_error, *r.history)) < 0.0)
        # limits on: the elbow and wrist cannot straighten fully, but it still stretches
        held = solve_ik(skel, skel.rest_pose(), {"rfingers": target}, backend=backend)
        assert floor <= held.error < floor + 0.05 * reach, (direction, held.error - floor, held.iterations)
        assert_within_limits(skel, skel.rest_pose().values, held.pose.values)


def test_never_ends_farther_than_it_started(cmu):
    rng = np.random.default_rng(6)
    chain = build_chain(cmu, ["lfoot", "rhand"])
    for k in range(10):
        pose = random_chain_pose(cmu, chain, rng)
        targets = {"lfoot": rng.normal(0, 40, 3), "rhand": rng.normal(0, 40, 3)}
        r = solve_ik(cmu, pose, targets, method=("dls", "sdls", "pinv")[k % 3], max_iterations=30)
        assert r.error <= r.initial_error + 1e-12


# --------------------------------------------------------------------------- singular


STRAIGHT_ASF = asf_text(
    """\
begin
  name a
  direction 0 1 0
  length 1
  axis 0 0 0 XYZ
  dof rx ry rz
end
begin
  name b
  direction 0 1 0
  length 1
  axis 0 0 0 XYZ
  dof rx rz
end
begin
  name c
  direction 0 1 0
  length 1
  axis 0 0 0 XYZ
  dof rx
end
""",
    ["root a", "a b", "b c"],
    "straight",
)


def test_pinv_reports_a_singular_straight_arm(write):
    skel = load_asf(write("straight.asf", STRAIGHT_ASF))
    rest = skel.rest_pose()  # all bones in a line: JJᵀ has rank 2
    target = (0.5, 2.0, 0.3)
    r = solve_ik(skel, rest, {"c": target}, start="a", method="pinv")
    assert r.reason == "singular" and not r.converged and r.iterations == 0
    assert np.all(np.isfinite(r.pose.values)) and math.isfinite(r.error)
    np.testing.assert_array_equal(r.pose.values, rest.values)
    # two DOFs can never give a full-rank 3-row Jacobian
    two = solve_ik(skel, rest.values + 0.3, {"c": target}, start="b", method="pinv", locked={"b": {"rz"}})
    assert two.reason == "singular"
    # damped least squares handles the same configuration
    for method in ("dls", "sdls"):
        d = solve_ik(skel, rest, {"c": target}, start="a", method=method)
        assert d.converged, method


# --------------------------------------------------------------------------- limits and locks


def test_dof_pushed_into_its_limit_leaves_the_jacobian(write):
    """The active set: a DOF at its limit that the step would push past is removed and
    the step recomputed without it, which gives exactly the step of the chain with
    that DOF locked, and a better one than clamping the unconstrained step."""
    skel = load_asf(write("straight.asf", STRAIGHT_ASF))
    i = skel.dof_index("b", "rx")
    v = skel.rest_pose().values.copy()
    v[skel.dof_index("a", "rx")] = 0.4
    v[i] = 0.25
    pose = Pose(v)
    # limits: everything wide open except b.rx, which sits at its upper limit 0.25
    lo = skel.lower_limits()
    assert np.all(np.isinf(lo))  # STRAIGHT_ASF has no limits; build a copy with one
    limited = load_asf(
        write(
            "limited.asf",
            STRAIGHT_ASF.replace(
                "    dof rx rz\n", "    dof rx rz\n    limits (-30 14.32394487827058)\n           (-180 180)\n"
            ),
        )
    )
    assert limited.upper_limits()[i] == pytest.approx(0.25)
    unconstrained = solve_ik(limited, pose, {"c": (0.0, 1.0, 2.0)}, start="a", limits=False, max_iterations=1)
    assert unconstrained.pose.values[i] > 0.25  # the free step pushes b.rx past its limit
    cfg = IKSettings(max_iterations=1, limit_bias=0.0)
    with_limits = solve_ik(limited, pose, {"c": (0.0, 1.0, 2.0)}, start="a", settings=cfg)
    as_locked = solve_ik(limited, pose, {"c": (0.0, 1.0, 2.0)}, start="a", settings=cfg, locked={"b": {"rx"}})
    assert with_limits.pose.values[i] == 0.25
    np.testing.assert_allclose(with_limits.pose.values, as_locked.pose.values, atol=1e-14)
    clamped = unconstrained.pose.values.copy()
    clamped[i] = 0.25
    clamped_err = np.linalg.norm(end_of(limited, Pose(clamped), "c") - (0.0, 1.0, 2.0))
    assert with_limits.error < clamped_err


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    eff=st.sampled_from(["rfingers", "lthumb", "head", "ltoes"]),
    method=st.sampled_from(["dls", "pinv", "sdls"]),
    far=st.booleans(),
    n_locks=st.integers(0, 4),
)
def test_limits_hold_and_locks_never_move(seed, eff, method, far, n_locks):
    skel = humanoid()
    rng = np.random.default_rng(seed)
    chain = build_chain(skel, [eff])
    pose = random_chain_pose(skel, chain, rng)
    v = pose.values.copy()
    # one DOF starts outside its limits: it may stay there, but not go further out
    j = int(rng.choice(chain.dofs))
    if np.isfinite(skel.upper_limits()[j]):
        v[j] = skel.upper_limits()[j] + 0.2
    pose = Pose(v)
    lockable = [(skel.bones[b].name, t) for b in chain.bones for t in skel.bones[b].dofs if t.startswith("r")]
    picks = [lockable[k] for k in rng.choice(len(lockable), size=min(n_locks, len(lockable)), replace=False)]
    locked: dict[str, set[str]] = {}
    for b, t in picks:
        locked.setdefault(b, set()).add(t)
    if far:
        target = rng.normal(0, 100, 3)
    else:
        target = end_of(skel, random_chain_pose(skel, chain, rng), eff)
    before = pose.values.copy()
    r = solve_ik(skel, pose, {eff: target}, locked=locked, method=method, max_iterations=40)
    after = r.pose.values
    np.testing.assert_array_equal(pose.values, before)  # pure
    assert_within_limits(skel, before, after)
    for b, ts in locked.items():
        for t in ts:
            k = skel.dof_index(b, t)
            assert after[k] == before[k]
    outside = np.setdiff1d(np.arange(skel.n_dofs), chain.dofs)
    np.testing.assert_array_equal(after[outside], before[outside])
    assert r.error <= r.initial_error + 1e-12
    assert r.reason in REASONS


def test_locking_a_whole_bone_with_an_empty_set(cmu):
    pose = cmu.rest_pose()
    target = end_of(cmu, pose, "rfingers") + (2.0, 3.0, -1.0)
    r = solve_ik(cmu, pose, {"rfingers": target}, start="lowerback", locked={"rhumerus": set(), "THORAX": ["rx"]})
    assert r.converged
    sl = cmu.bone("rhumerus").dof_slice
    np.testing.assert_array_equal(r.pose.values[sl], pose.values[sl])
    assert r.pose.values[cmu.dof_index("thorax", "rx")] == 0.0


def test_no_limits_lets_dofs_leave_their_range(cmu):
    chain = build_chain(cmu, ["rfingers"], "rclavicle")
    target = forward_kinematics(cmu, cmu.rest_pose())[cmu.index("rclavicle")] + (0, 0, -12.0)
    free = solve_ik(cmu, cmu.rest_pose(), {"rfingers": target}, start="rclavicle", limits=False)
    lo, hi = cmu.lower_limits()[chain.dofs], cmu.upper_limits()[chain.dofs]
    out = free.pose.values[chain.dofs]
    assert np.any((out < lo - 1e-9) | (out > hi + 1e-9))
    held = solve_ik(cmu, cmu.rest_pose(), {"rfingers": target}, start="rclavicle")
    assert_within_limits(cmu, cmu.rest_pose().values, held.pose.values)


# --------------------------------------------------------------------------- stalls


def test_stall_at_limits_is_detected_and_recovered(cmu):
    """Without the mid-range pull and without re-seeding, the tightly limited
    rclavicle -> rfingers chain stalls on many reachable targets; re-seeding
    recovers them."""
    chain = build_chain(cmu, ["rfingers"], "rclavicle")
    rng = np.random.default_rng(5)
    rest = cmu.rest_pose()
    bare = IKSettings(limit_bias=0.0, restarts=0)
    stalled = recovered = 0
    for _ in range(40):
        target = end_of(cmu, random_chain_pose(cmu, chain, rng), "rfingers")
        r0 = solve_ik(cmu, rest, {"rfingers": target}, start="rclavicle", settings=bare)
        if r0.converged:
            continue
        assert r0.reason == "stalled" and r0.restarts == 0
        stalled += 1
        r = solve_ik(cmu, rest, {"rfingers": target}, start="rclavicle", settings=bare, restarts=10, max_iterations=400)
        assert r.error <= r0.error
        recovered += r.converged
        if r.converged:
            assert r.restarts >= 1
    assert stalled >= 5, "the scenario no longer stalls; pick a harder one"
    assert recovered / stalled >= 0.9, f"recovered {recovered}/{stalled}"


def test_unreachable_target_is_not_reseeded(cmu):
    target = forward_kinematics(cmu, cmu.rest_pose())[cmu.index("rclavicle")] + (0, 0, 200.0)
    r = solve_ik(cmu, cmu.rest_pose(), {"rfingers": target}, start="rclavicle")
    assert r.reason == "stalled" and r.restarts == 0


# --------------------------------------------------------------------------- several effectors


def test_feet_stay_pinned_while_a_hand_reaches(cmu):
    amc = load_amc(sample("cmu_07/07_05-walk.amc"), cmu)
    pose = amc[0]
    p = forward_kinematics(cmu, pose)
    feet = {"lfoot": p[cmu.index("lfoot")], "rfoot": p[cmu.index("rfoot")]}
    hand = p[cmu.index("rhand")] + (3.0, 4.0, 2.0)
    r = solve_ik(cmu, pose, {**feet, "rhand": hand}, weights={"lfoot": 5.0, "rfoot": 5.0})
    assert r.converged
    q = forward_kinematics(cmu, r.pose)
    for n, t in feet.items():
        assert np.linalg.norm(q[cmu.index(n)] - t) < EPS
    assert np.linalg.norm(q[cmu.index("rhand")] - hand) < EPS


def test_weights_decide_the_compromise(cmu):
    """Fingers and thumb of one hand pulled 40 units apart: the hand cannot serve
    both, and the heavier effector ends nearer its target."""
    pose = cmu.rest_pose()
    p = forward_kinematics(cmu, pose)
    hand = p[cmu.index("rhand")]
    targets = {"rfingers": hand + (0, 0, 40.0), "rthumb": hand - (0, 0, 40.0)}

    def dists(weights):
        r = solve_ik(cmu, pose, targets, start="rclavicle", weights=weights, limits=False)
        assert not r.converged
        return {n: math.dist(r.positions[n], t) for n, t in targets.items()}

    even = dists(None)
    a = dists({"rfingers": 10.0, "rthumb": 1.0})
    b = dists({"rfingers": 1.0, "rthumb": 10.0})
    assert a["rfingers"] < even["rfingers"] - 1.0 and a["rthumb"] > even["rthumb"] + 1.0
    assert b["rthumb"] < even["rthumb"] - 1.0 and b["rfingers"] > even["rfingers"] + 1.0


# --------------------------------------------------------------------------- results and errors


def test_result_fields(cmu):
    pose = cmu.rest_pose()
    target = end_of(cmu, pose, "lfingers") + (1.0, 2.0, 0.5)
    r = solve_ik(cmu, pose, {"lfingers": target}, start="lowerback")
    assert r.converged and r.reason == "converged" and r.iterations == len(r.history) > 0
    assert r.history[-1] == r.error and r.initial_error == pytest.approx(
        math.dist(end_of(cmu, pose, "lfingers"), target)
    )
    assert isinstance(r.pose, Pose) and r.pose.values.shape == (cmu.n_dofs,)
    assert set(r.positions) == {"lfingers"}
    done = solve_ik(cmu, r.pose, {"lfingers": target}, start="lowerback")
    assert done.converged and done.iterations == 0 and done.history == ()
    one = solve_ik(cmu, pose, {"lfingers": target + (0, 5, 0)}, start="lowerback", max_iterations=1)
    assert one.iterations == 1 and one.reason == "max_iterations" and one.error < one.initial_error


def test_result_fields_after_restarts(cmu):
    """Re-seeded solves: history is the best error so far over all attempts, so it
    never rises, has one entry per iteration and ends at the returned error."""
    chain = build_chain(cmu, ["rfingers"], "rclavicle")
    rng = np.random.default_rng(5)
    rest = cmu.rest_pose()
    bare = IKSettings(limit_bias=0.0)  # stalls at the tight limits often: many restarts
    restarted = 0
    for _ in range(40):
        target = end_of(cmu, random_chain_pose(cmu, chain, rng), "rfingers")
        r = solve_ik(cmu, rest, {"rfingers": target}, start="rclavicle", settings=bare, max_iterations=300)
        assert r.iterations == len(r.history)
        if r.iterations:
            assert r.history[-1] == r.error
        assert np.all(np.diff((r.initial_error, *r.history)) <= 0.0)
        assert math.dist(end_of(cmu, r.pose, "rfingers"), target) == pytest.approx(r.error, abs=1e-9)
        restarted += r.restarts > 0
    assert restarted >= 5, "the scenario no longer restarts; pick a harder one"


def test_pure_for_arrays_too(cmu):
    values = np.zeros(cmu.n_dofs)
    target = end_of(cmu, cmu.rest_pose(), "head") + (1, -1, 1)
    r = solve_ik(cmu, values, {"head": target})
    assert np.all(values == 0.0) and r.converged


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"targets": {"nose": (0, 0, 0)}}, BoneNameError, "valid bones: root"),
        ({"targets": {"rfingers": (0, 0)}}, IKViewerError, "three numbers"),
        ({"targets": {"rfingers": (0, "x", 0)}}, IKViewerError, "three numbers"),
        ({"targets": {"rfingers": (0, math.nan, 0)}}, IKViewerError, "finite"),
        ({"start": "lfemur"}, ChainError, "valid start bones: rfingers, rhand, rwrist"),
        ({"locked": {"rhumerus": {"rq"}}}, BoneNameError, "has no dof 'rq'"),
        ({"weights": {"rfingers": 0.0}}, SettingsError, "weight of 'rfingers' must be > 0"),
        ({"weights": {"lhand": 1.0}}, IKViewerError, "no target"),
        ({"step": 2.0}, SettingsError, "step must be in (0, 1], got 2.0"),
        ({"root_translation": True, "start": "thorax"}, ChainError, "root translation"),
        ({"pose": np.zeros(3)}, IKViewerError, "pose must have shape"),
    ],
)
def test_bad_input_raises_project_errors(cmu, kwargs, error, message):
    args = {"pose": cmu.rest_pose(), "targets": {"rfingers": (1.0, 2.0, 3.0)}, **kwargs}
    with pytest.raises(error) as info:
        solve_ik(cmu, **args)
    assert message in str(info.value)
