"""Mutated BVH samples: nothing but a loaded skeleton and motion or a ParseError may come out."""

from __future__ import annotations

import random
import re
import warnings

import numpy as np
import pytest
from mutate import mutate
from samples import BVH_FILES, bvh_sample

import ik_viewer
from ik_viewer import IKViewerError
from ik_viewer.formats.bvh import MultipleRootsWarning, format_bvh, load_bvh

pytestmark = pytest.mark.slow

MUTATIONS = 250
WORDS = [
    b"{",
    b"}",
    b"{ }",
    b"ROOT",
    b"JOINT",
    b"End",
    b"Site",
    b"OFFSET",
    b"CHANNELS",
    b"3",
    b"7",
    b"-1",
    b"Xrotation",
    b"Wrotation",
    b"Xposition",
    b"MOTION",
    b"HIERARCHY",
    b"Frames:",
    b"Frame Time:",
    b"nan",
    b"inf",
    b"1e999",
    b"-1.2e-05",
    b".",
    b"-",
    b"\xc2\xb2",
    b"\x00",
    b"",
]


def _check(path, outcomes):
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", MultipleRootsWarning)
            skel, motion = load_bvh(path)
    except IKViewerError as e:
        assert isinstance(e, ik_viewer.ParseError), e
        assert e.line >= 1 and str(e).startswith(f"{path}:{e.line}: ")
        outcomes["error"] += 1
        return
    positions = ik_viewer.forward_kinematics(skel, motion)
    assert np.isfinite(positions).all() or b"e30" in path.read_bytes() or b"E30" in path.read_bytes()
    assert len(motion) == motion.frame_numbers[-1] if len(motion) else True
    format_bvh(skel, motion[0] if len(motion) else skel.rest_pose())  # whatever loads can be written
    outcomes["ok"] += 1


@pytest.mark.parametrize("name", BVH_FILES)
def test_mutated_samples_give_only_parse_errors(tmp_path, name):
    rng = random.Random(name)
    data = bvh_sample(name).read_bytes()
    if len(data) > 100_000:  # keep the large samples' runs short: their first 20 frames
        head, sep, rest = data.partition(b"Frame Time:")
        time_line, _, frames = rest.partition(b"\n")
        head = re.sub(rb"Frames:\s*\d+", b"Frames: 20", head)
        data = head + sep + time_line + b"\n" + b"\n".join(frames.splitlines()[:20]) + b"\n"
        (tmp_path / "head.bvh").write_bytes(data)
        assert len(load_bvh(tmp_path / "head.bvh")[1]) == 20
    outcomes = {"ok": 0, "error": 0}
    for n in range(MUTATIONS):
        p = tmp_path / f"m{n}.bvh"
        p.write_bytes(mutate(data, rng, WORDS, [*WORDS, b"1", b"\r"], bvh=True))
        _check(p, outcomes)
    assert outcomes["error"] > MUTATIONS // 10  # the mutations really do break files
    assert outcomes["ok"] > 0  # ... and some survive (CR endings, harmless edits)
