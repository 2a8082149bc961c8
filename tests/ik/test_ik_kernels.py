"""The generated kernels carry their source in a frozen :class:`Kernel`, and the same source
compiled over numpy lanes gives the float kernel's numbers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from samples import humanoid

from ik_viewer import build_chain
from ik_viewer.ik.kernels.codegen import LANE_MATH, Kernel

SKEL = humanoid()


def test_kernel_is_frozen_and_keeps_its_source() -> None:
    chain = build_chain(SKEL, ["rhand"], "lowerback")
    kernel = chain.generated()
    assert isinstance(kernel, Kernel)
    assert kernel.fn is chain.python_kernel()
    assert kernel.source.startswith("def kernel(q, base, v, jac):\n")
    assert kernel.fn.__doc__ is None  # the source is not stashed on the function
    with pytest.raises(dataclasses.FrozenInstanceError):
        kernel.source = ""  # type: ignore[misc]


def test_kernel_over_lanes_equals_the_float_kernel() -> None:
    chain = build_chain(SKEL, ["rhand"], "lowerback")
    kernel = chain.generated()
    lanes = kernel.over(LANE_MATH)
    assert lanes.source == kernel.source and lanes.fn is not kernel.fn
    rng = np.random.default_rng(5)
    values = SKEL.rest_pose().values + rng.normal(0.0, 0.4, SKEL.n_dofs)
    lst = values.tolist()
    q = [lst[j] for j in chain.var_list()]
    base = chain.base_frame(lst)
    p, jac = kernel.fn(q, base, lst, True)
    lane_q = [np.array([x, x]) for x in q]
    lane_p, lane_jac = lanes.fn(lane_q, base, lst, True)
    assert np.array_equal(np.broadcast_to(np.array(lane_p, dtype=float).T, (2, len(p)))[0], np.array(p))
    flat = [np.broadcast_to(x, 2)[1] for row in lane_jac for x in row]
    assert np.array_equal(np.array(flat), np.array([x for row in jac for x in row]))
