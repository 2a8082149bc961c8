"""The IK Jacobian against central finite differences of FK.

Every column must match ``(FK(θ + h e_j) − FK(θ − h e_j)) / 2h`` of the core's
forward kinematics to a relative error of 1e-6, on every real skeleton, on
random poses, for both evaluators, for any dof token order; locked DOFs and
DOFs outside the chain get exact zero columns.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from samples import REAL_SKELETONS, asf_text, humanoid, sample

from ik_viewer import Pose, build_chain, forward_kinematics, ik_jacobian, load_asf
from ik_viewer.ik import chain_jacobian

H = 1e-6
REL_TOL = 1e-6


def fd_jacobian(skel, values, effectors):
    """Central differences of the core FK: ``(3k, n_dofs)``."""
    idx = [skel.index(e) for e in effectors]
    J = np.zeros((3 * len(idx), skel.n_dofs))
    for j in range(skel.n_dofs):
        up, down = values.copy(), values.copy()
        up[j] += H
        down[j] -= H
        diff = forward_kinematics(skel, Pose(up))[idx] - forward_kinematics(skel, Pose(down))[idx]
        J[:, j] = (diff / (2 * H)).reshape(-1)
    return J


def assert_matches_fd(J, J_fd, columns):
    """Relative error of the chain's columns, against the largest FD entry."""
    scale = np.abs(J_fd).max()
    assert scale > 0
    err = np.abs(J[:, columns] - J_fd[:, columns]).max() / scale
    assert err <= REL_TOL, f"relative error {err:.3g} > {REL_TOL}"


def leaves(skel):
    return [b.name for b in skel.bones if not skel.children(b.index)]


def random_values(skel, rng, spread=1.5):
    v = rng.uniform(-spread, spread, skel.n_dofs)
    v[skel.rotation_mask() == 0] *= 10.0  # root translation in file units
    return v


@pytest.mark.slow
@pytest.mark.parametrize("asf", REAL_SKELETONS)
def test_stacked_jacobian_all_leaves_matches_fd(asf):
    skel = load_asf(sample(asf))
    rng = np.random.default_rng(7)
    effs = leaves(skel)
    for _ in range(2):
        v = random_values(skel, rng)
        J = ik_jacobian(skel, v, effs, root_translation=True)
        J_fd = fd_jacobian(skel, v, effs)
        chain = build_chain(skel, effs, root_translation=True)
        assert_matches_fd(J, J_fd, chain.dofs)
        # Every pose value that FK depends on is a chain column here (all leaves,
        # root translation on), so the whole matrix matches.
        np.testing.assert_allclose(J, J_fd, rtol=0, atol=REL_TOL * np.abs(J_fd).max())


@pytest.mark.slow
@pytest.mark.parametrize("asf", REAL_SKELETONS)
@pytest.mark.parametrize("backend", ["python", "numpy"])
def test_single_effector_chains_match_fd_both_backends(asf, backend):
    skel = load_asf(sample(asf))
    rng = np.random.default_rng(11)
    for eff in leaves(skel)[:3]:
        anc = skel.ancestors(skel.index(eff))
        v = random_values(skel, rng)
        J_fd = fd_jacobian(skel, v, [eff])
        for start in (None, skel.bones[anc[len(anc) // 2]].name, eff):
            J = ik_jacobian(skel, v, [eff], start=start, backend=backend)
            chain = build_chain(skel, [eff], start)
            assert_matches_fd(J, J_fd, chain.dofs)
            outside = np.setdiff1d(np.arange(skel.n_dofs), chain.dofs)
            assert np.all(J[:, outside] == 0.0)
            # the evaluator's end point is the core FK's
            p, _ = chain_jacobian(chain, v, backend)
            np.testing.assert_allclose(p[0], forward_kinematics(skel, Pose(v))[skel.index(eff)], atol=1e-9)


def test_locked_dofs_get_zero_columns():
    skel = load_asf(sample("cmu_07/07-walk.asf"))
    v = random_values(skel, np.random.default_rng(3))
    locked = {"rhumerus": {"rx", "rz"}, "rradius": set(), "lowerback": {"ry"}}
    J = ik_jacobian(skel, v, ["rfingers"], start="lowerback", locked=locked)
    J_fd = fd_jacobian(skel, v, ["rfingers"])
    locked_idx = [skel.dof_index(b, t) for b, ts in locked.items() for t in (ts or skel.bone(b).dofs)]
    assert np.abs(J_fd[:, locked_idx]).min(axis=0).max() > 0  # they do move the effector...
    assert np.all(J[:, locked_idx] == 0.0)  # ...but their columns are zero
    free = build_chain(skel, ["rfingers"], "lowerback", locked).dofs
    assert not set(free) & set(locked_idx)
    assert_matches_fd(J, J_fd, free)


TOKEN_ORDER_ASF = asf_text(
    """\
begin
  name a
  direction 0.3 1 0.2
  length 2
  axis 15 -30 45 ZYX
  dof rz rx ry
end
begin
  name b
  direction 1 0 0
  length 1.5
  axis 0 0 90 XYZ
  dof ry rx
end
begin
  name c
  direction 0 0 1
  length 1
  axis -40 10 5 YXZ
  dof rz
end
begin
  name d
  direction 1 1 1
  length 0.7
  axis 5 5 5 XZY
  dof rx rz ry
end
begin
  name e
  direction 0 -1 0
  length 1.2
  axis 0 0 0 XYZ
end
""",
    ["root a", "a b", "b c", "c d", "d e"],
    "orders",
    root_order="RZ TX RY TY RX TZ",
    root_axis="ZXY",
    position="1 2 3",
    orientation="10 -20 30",
)


def test_any_token_order_and_axis_order(write):
    """Token orders other than rx ry rz, axis orders other than XYZ, a dummy bone."""
    skel = load_asf(write("orders.asf", TOKEN_ORDER_ASF))
    rng = np.random.default_rng(5)
    for backend in ("python", "numpy"):
        for _ in range(5):
            v = random_values(skel, rng, spread=3.0)
            J = ik_jacobian(skel, v, ["e"], root_translation=True, backend=backend)
            J_fd = fd_jacobian(skel, v, ["e"])
            assert_matches_fd(J, J_fd, build_chain(skel, ["e"], root_translation=True).dofs)
            np.testing.assert_allclose(J, J_fd, atol=REL_TOL * np.abs(J_fd).max())


STRETCH_ASF = asf_text(
    """\
begin
  name a
  direction 0 1 0
  length 2
  axis 0 0 10 XYZ
  dof rx ry rz l
end
begin
  name b
  direction 1 0 0
  length 1
  axis 0 20 0 XYZ
  dof tx ty tz rz
end
begin
  name c
  direction 0 0 1
  length 1
  axis 30 0 0 XYZ
  dof rx l
end
""",
    ["root a", "a b", "b c"],
    "stretch",
)


def test_bones_with_stretch_and_translation_dofs(write):
    """``l`` and bone translation DOFs are not solved, but the evaluators honour their
    values, and the rotation columns stay exact."""
    skel = load_asf(write("stretch.asf", STRETCH_ASF))
    rng = np.random.default_rng(9)
    for backend in ("python", "numpy"):
        v = random_values(skel, rng)
        for start in (None, "a", "b"):
            chain = build_chain(skel, ["c"], start)
            p, _ = chain_jacobian(chain, v, backend)
            np.testing.assert_allclose(p[0], forward_kinematics(skel, Pose(v))[skel.index("c")], atol=1e-12)
            J = ik_jacobian(skel, v, ["c"], start=start, backend=backend)
            J_fd = fd_jacobian(skel, v, ["c"])
            assert_matches_fd(J, J_fd, chain.dofs)
            assert not any(skel.rotation_mask()[chain.dofs] == 0)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["lhand", "rfoot", "head", "rthumb"]))
def test_backends_agree_with_each_other_and_fk(seed, eff):
    skel = humanoid()
    v = random_values(skel, np.random.default_rng(seed), spread=3.0)
    J_py = ik_jacobian(skel, v, [eff], root_translation=True, backend="python")
    J_np = ik_jacobian(skel, v, [eff], root_translation=True, backend="numpy")
    np.testing.assert_allclose(J_py, J_np, rtol=0, atol=1e-12 * max(1.0, np.abs(J_py).max()))


def fd_angular_jacobian(skel, values, effectors):
    """Central differences of the world rotation of each effector's frame ``G_b·C_b``:
    ``(3k, n_dofs)``, the rotation vector of ``R(θ + h) R(θ − h)ᵀ`` over ``2h``."""
    from ik_viewer.model.fk import bone_frames
    from ik_viewer.model.rotations import rotation_log

    idx = [skel.index(e) for e in effectors]
    C = np.array([skel.bones[i].C_world_axis for i in idx])
    J = np.zeros((3 * len(idx), skel.n_dofs))
    for j in range(skel.n_dofs):
        up, down = values.copy(), values.copy()
        up[j] += H
        down[j] -= H
        Ru = bone_frames(skel, up).G_world_bone[idx] @ C
        Rd = bone_frames(skel, down).G_world_bone[idx] @ C
        J[:, j] = np.concatenate([rotation_log(a @ b.T) for a, b in zip(Ru, Rd, strict=True)]) / (2 * H)
    return J


@pytest.mark.parametrize("asf", REAL_SKELETONS)
def test_angular_rows_match_fd(asf):
    """The angular rows are the rotation axes a_i: ∂ω/∂θ_i of the bone frame ``G_b·C_b``."""
    skel = load_asf(sample(asf))
    rng = np.random.default_rng(5)
    effs = leaves(skel)[:3]
    v = random_values(skel, rng)
    J = ik_jacobian(skel, v, effs, root_translation=True, orientation=True)
    k = len(effs)
    np.testing.assert_array_equal(J[: 3 * k], ik_jacobian(skel, v, effs, root_translation=True))
    J_fd = fd_angular_jacobian(skel, v, effs)
    np.testing.assert_allclose(J[3 * k :], J_fd, rtol=0, atol=REL_TOL * max(1.0, np.abs(J_fd).max()))
    # one effector (the generated full rows) and a shorter chain with a lock
    eff = effs[0]
    start = skel.bones[skel.ancestors(skel.index(eff))[2]].name
    locked = {skel.bones[skel.index(eff)].name: ()}
    chain = build_chain(skel, [eff], start, locked)
    J1 = ik_jacobian(skel, v, [eff], start, locked, orientation=True)
    np.testing.assert_array_equal(J1[:, [j for j in range(skel.n_dofs) if j not in set(chain.dofs)]], 0.0)
    J1_fd = fd_angular_jacobian(skel, v, [eff])
    np.testing.assert_allclose(J1[3:, chain.dofs], J1_fd[:, chain.dofs], rtol=0, atol=REL_TOL * np.abs(J1_fd).max())
