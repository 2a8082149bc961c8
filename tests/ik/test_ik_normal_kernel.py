"""The normal-equations kernel (the float backend's evaluator) equals the normal equations built
with numpy from the plain kernel's Jacobian, with and without column scales."""

from __future__ import annotations

import math

import numpy as np
import pytest
from samples import humanoid

from ik_viewer import build_chain

SKEL = humanoid()


@pytest.mark.parametrize(
    ("effector", "start", "root_translation"),
    [("rfingers", "lowerback", False), ("ltoes", "lfemur", False), ("head", None, True), ("lfingers", None, False)],
)
@pytest.mark.parametrize("scaled", [False, True])
def test_normal_kernel_equals_numpy_normal_equations(effector, start, root_translation, scaled) -> None:
    chain = build_chain(SKEL, [effector], start, root_translation=root_translation)
    n = chain.n_columns
    rng = np.random.default_rng(3)
    mids = np.array(chain.mid_range())
    for _ in range(5):
        values = SKEL.rest_pose().values + rng.normal(0.0, 0.6, SKEL.n_dofs)
        lst = values.tolist()
        q = [lst[j] for j in chain.var_list()]
        base = chain.base_frame(lst)
        sc = rng.uniform(0.1, 1.0, n).tolist() if scaled else None
        goal = tuple(rng.normal(0.0, 10.0, 3))
        p, e, d2, err, eqs = chain.normal_kernel(scaled)(q, base, lst, sc, goal, 1e-3)
        x, y, z, A, c, u = eqs
        p_ref, rows = chain.python_kernel()(q, base, lst, True)
        e_ref = np.array(goal) - np.array(p_ref)
        np.testing.assert_array_equal(e, e_ref)
        assert d2 == pytest.approx(float(e_ref @ e_ref), rel=1e-14) and err == math.sqrt(d2)
        met = chain.normal_kernel(scaled)(q, base, lst, sc, tuple(p_ref), 1e-3)  # the target met: no equations
        assert met[3] == 0.0 and met[4] is None
        s = np.array(sc) if scaled else np.ones(n)
        JS = np.array(rows) * s
        theta = np.array(q[:n])
        u_ref = np.where(np.isfinite(mids), (np.where(np.isfinite(mids), mids, 0.0) - theta) * s, 0.0)
        size = max(1.0, float(np.abs(JS).max()) ** 2)
        np.testing.assert_array_equal(p, p_ref)
        np.testing.assert_allclose(np.array([x, y, z]), JS, rtol=0, atol=1e-14 * size)
        M = JS @ JS.T
        np.testing.assert_allclose(A, M[np.triu_indices(3)], rtol=0, atol=1e-12 * size)
        np.testing.assert_allclose(u, u_ref, rtol=0, atol=1e-14)
        np.testing.assert_allclose(c, JS @ u_ref, rtol=0, atol=1e-12 * size * max(1.0, float(np.abs(u_ref).sum())))
        assert all(v == 0.0 for v, m in zip(u, mids, strict=True) if math.isnan(m))  # no range: no pull


@pytest.mark.parametrize("n", [1, 2, 19])
def test_generated_step_and_sums_are_the_loops_floats(n) -> None:
    """The float backend's unrolled step and active-set sums give, bit for bit, the floats of the
    loops over the columns they replace (columns zeroed as the active set zeroes them)."""
    from operator import mul

    from ik_viewer.ik.kernels.codegen import generate_normal_sums, generate_step

    rng = np.random.default_rng(n)
    x, y, z, u, sc = (rng.normal(0.0, 3.0, n).tolist() for _ in range(5))
    for j in range(0, n, 3):  # dropped columns
        x[j] = y[j] = z[j] = u[j] = 0.0
    y0, y1, y2, g = rng.normal(0.0, 1.0, 4).tolist()
    A, c = generate_normal_sums(n).fn(x, y, z, u)
    rows = (x, y, z)
    assert A == tuple(sum(map(mul, rows[i], rows[k])) for i, k in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)))
    assert c == tuple(sum(map(mul, row, u)) for row in rows)
    plain = [a * y0 + b * y1 + w * y2 for a, b, w in zip(x, y, z, strict=True)]
    pulled = [a * y0 + b * y1 + w * y2 + g * m for a, b, w, m in zip(x, y, z, u, strict=True)]
    for scaled in (False, True):
        for pull, want in ((False, plain), (True, pulled)):
            got = generate_step(n, scaled, pull).fn(x, y, z, u, sc if scaled else None, y0, y1, y2, g)
            assert got == ([d * s for d, s in zip(want, sc, strict=True)] if scaled else want)
