"""Mutated real files: nothing but a loaded skeleton/motion or ParseError may come out."""

from __future__ import annotations

import random

import numpy as np
import pytest
from mutate import mutate
from samples import REAL_PAIRS, sample

import ik_viewer
from ik_viewer import IKViewerError

pytestmark = pytest.mark.slow

MUTATIONS = 300


WORDS = [b"nan", b"inf", b"-", b"(", b"1e999", b"1e-300", b"1e300", b"\xc2\xb2", b"begin", b"end", b":root", b"root"]
WORDS += [b"xyz", b""]
TAILS = [b"1", b"x", b"(1 2)", b"#", b"\r"]


@pytest.mark.parametrize("asf,amc", REAL_PAIRS)
def test_mutated_files_give_only_parse_errors(tmp_path, asf, amc):
    rng = random.Random(f"{asf}{amc}")
    asf_bytes = sample(asf).read_bytes()
    amc_bytes = sample(amc).read_bytes()
    skel = ik_viewer.load_asf(sample(asf))
    outcomes = {"ok": 0, "error": 0}
    for n in range(MUTATIONS):
        p = tmp_path / f"m{n}"
        if n % 2:
            p.write_bytes(mutate(asf_bytes, rng, WORDS, TAILS, bvh=False))
            load = lambda p=p: ik_viewer.load_asf(p)  # noqa: E731
        else:
            p.write_bytes(mutate(amc_bytes, rng, WORDS, TAILS, bvh=False))
            load = lambda p=p: ik_viewer.load_amc(p, skel)  # noqa: E731
        try:
            result = load()
        except IKViewerError as e:
            assert isinstance(e, ik_viewer.ParseError)
            assert e.line >= 1 and str(e).startswith(f"{p}:{e.line}: ")
            outcomes["error"] += 1
        else:
            # whatever loads gives finite FK, unless a mutation wrote a number near overflow
            if isinstance(result, ik_viewer.Skeleton):
                positions = ik_viewer.forward_kinematics(result, result.rest_pose())
            else:
                positions = ik_viewer.forward_kinematics(skel, result)
            assert np.isfinite(positions).all() or b"1e300" in p.read_bytes()
            outcomes["ok"] += 1
    assert outcomes["error"] > MUTATIONS // 10  # the mutations really do break files
