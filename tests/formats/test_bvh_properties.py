"""Hypothesis: random BVH hierarchies, channel orders and poses; random ASF skeletons to BVH; the number reader.

Each random hierarchy is written as text here (not by ik_viewer), loaded, and
checked against the reference FK of test_bvh_reference; then re-written in a
random order, and as ASF/AMC, and read back with the same FK.
"""

from __future__ import annotations

import io
import math
import re
import warnings

import numpy as np
import pytest
from bvh_reference import check_against_reference, parse, positions, size_of
from hypothesis import given, settings
from hypothesis import strategies as st
from samples import ANGLE, random_skeletons

import ik_viewer
from ik_viewer.formats.bvh import ORDERS, PositionRuleWarning, format_asf, format_bvh, load_bvh, to_acclaim, to_bvh
from ik_viewer.formats.bvh._format import format_rows
from ik_viewer.formats.bvh._numbers import padded, parse_numbers, token_at
from ik_viewer.model.fk import bone_frames

CHANNELS = ["Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"]
coordinate = st.one_of(st.just(0.0), st.floats(-10, 10, allow_nan=False).map(lambda v: round(v, 3)))
offsets = st.tuples(coordinate, coordinate, coordinate)


@st.composite
def hierarchies(draw) -> str:
    """A random BVH file: tree shape, channel subsets in any order, offsets (some zero or shared), End Sites."""
    n = draw(st.integers(1, 10))
    parents = [-1] + [draw(st.integers(0, i - 1)) for i in range(1, n)]
    shared = draw(offsets)
    lines = ["HIERARCHY"]
    n_channels = 0

    def block(i: int, depth: int) -> None:
        nonlocal n_channels
        pad = "  " * depth
        lines.append(f"{pad}{'ROOT' if i == 0 else 'JOINT'} j{i}:{draw(st.sampled_from(['a', 'B_1', 'x2']))}")
        lines.append(pad + "{")
        off = shared if draw(st.booleans()) else draw(offsets)
        lines.append(f"{pad}  OFFSET {off[0]!r} {off[1]!r} {off[2]!r}")
        chans = draw(st.permutations(CHANNELS))[: draw(st.integers(0, 6))]
        lines.append(f"{pad}  CHANNELS {len(chans)} {' '.join(chans)}".rstrip())
        n_channels += len(chans)
        kids = [k for k in range(n) if parents[k] == i]
        sites = draw(st.integers(0 if kids else 1, 2 if kids else 1))
        order = ["joint"] * len(kids) + ["site"] * sites
        for kind in draw(st.permutations(order)):
            if kind == "joint":
                block(kids.pop(0), depth + 1)
            else:
                e = shared if draw(st.booleans()) else draw(offsets)
                lines.extend(
                    [f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {e[0]!r} {e[1]!r} {e[2]!r}", f"{pad}  }}"]
                )
        lines.append(pad + "}")

    block(0, 0)
    n_frames = draw(st.integers(1, 3))
    values = draw(
        st.lists(
            st.floats(-400, 400, allow_nan=False).map(lambda v: round(v, 4)),
            min_size=n_frames * n_channels,
            max_size=n_frames * n_channels,
        )
    )
    lines += ["MOTION", f"Frames: {n_frames}", "Frame Time: 0.0333333"]
    for f in range(n_frames):
        lines.append(" ".join(repr(v) for v in values[f * n_channels : (f + 1) * n_channels]))
    return "\n".join(lines) + "\n"


def _fk_points(skel, motion):
    fr = bone_frames(skel, motion.values)
    return {b.name: np.stack([fr.start_world[:, b.index], fr.end_world[:, b.index]], 1) for b in skel.bones}


def _recorded(fn, *args, **kwargs):
    """``fn(...)`` and the PositionRuleWarning messages it gave."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = fn(*args, **kwargs)
    return out, [str(w.message) for w in caught if issubclass(w.category, PositionRuleWarning)]


def _assert_same_fk(skel, motion, skel2, motion2, tol, joints_only):
    """Every bone of the first skeleton starts and ends alike in the second; or, where the writer wrote OFFSETs
    as 0 (and said so), every joint's position alike (the ends and helpers of their parents then differ)."""
    a, b = _fk_points(skel, motion), _fk_points(skel2, motion2)
    if joints_only:
        for name in (x.name for x in skel.bones if not x.helper):
            np.testing.assert_allclose(b[name][:, 0], a[name][:, 0], rtol=0, atol=tol, err_msg=name)
        return
    for k in a:
        np.testing.assert_allclose(b[k], a[k], rtol=0, atol=tol, err_msg=k)


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(hierarchies(), st.sampled_from([None, *ORDERS]))
def test_random_hierarchies_load_exactly_and_rewrite_exactly(tmp_path_factory, text, order):
    path = tmp_path_factory.mktemp("h") / "h.bvh"
    path.write_text(text)
    (skel, motion), said = _recorded(load_bvh, path)
    # Random values are far from both rules' rest positions: check by the rule the reader says it chose.
    rule = "add" if said and "read as added to OFFSET" in said[0] else "replace"
    joints, values, _ = parse(text)
    size = size_of(np.array([p for f in values for p in positions(joints, f, rule)[0]]))
    check_against_reference(text, skel, motion, 1e-9 * size, rule)
    # re-written in another order (or as it was), read back: the same FK, the same joints
    again = tmp_path_factory.mktemp("h") / "again.bvh"
    text2, zeroed = _recorded(format_bvh, skel, motion, order=order)
    again.write_text(text2)
    (skel2, motion2), said2 = _recorded(load_bvh, again)
    assert not any("added to OFFSET (" in m for m in said2)  # what the writer wrote reads by BVH.md's rule
    _assert_same_fk(skel, motion, skel2, motion2, 1e-9 * size, bool(zeroed))
    assert zeroed or {b.name for b in skel.bones} == {b.name for b in skel2.bones}
    if order is None and not zeroed:
        # as it was: the same channels and values (by BVH.md's rule), less position channels below the root
        # that never leave OFFSET
        joints2, values2, _ = parse(again.read_text())
        assert [j.name for j in joints2] == [j.name for j in joints]
        col, col2 = 0, 0
        for j, j2 in zip(joints, joints2):
            for c in j.channels:
                if c in j2.channels:
                    moved = values[:, col] + (j.offset["XYZ".index(c[0])] if rule == "add" and "pos" in c else 0)
                    got = values2[:, col2 + j2.channels.index(c)]
                    np.testing.assert_allclose(got, moved, rtol=1e-15, atol=1e-15 * size)
                else:
                    assert j.parent >= 0 and c.endswith("position"), (j.name, c)
                col += 1
            col2 += len(j2.channels)
    # as ASF/AMC
    asf = to_acclaim(skel)
    d = tmp_path_factory.mktemp("h")
    (d / "h.asf").write_text(format_asf(asf))
    ik_viewer.write_amc(d / "h.amc", asf, motion)
    skel3 = ik_viewer.load_asf(d / "h.asf")
    motion3 = ik_viewer.load_amc(d / "h.amc", skel3)
    p1 = ik_viewer.forward_kinematics(asf, motion)
    np.testing.assert_allclose(ik_viewer.forward_kinematics(skel3, motion3), p1, rtol=0, atol=1e-9 * size)


dof_lists = st.lists(st.sampled_from(["rx", "ry", "rz", "tx", "ty", "tz"]), unique=True, max_size=6)


@st.composite
def acclaim_skeletons(draw):
    """Random ASF-style skeletons: any axis frame, any DOF subset and order (translations too)."""
    skel = draw(random_skeletons(8, st.permutations(["tx", "ty", "tz", "rx", "ry", "rz"]), dof_lists))
    n_frames = draw(st.integers(1, 4))
    values = np.array(draw(st.lists(ANGLE, min_size=skel.n_dofs * n_frames, max_size=skel.n_dofs * n_frames)))
    return skel, ik_viewer.Motion(values.reshape(n_frames, skel.n_dofs), np.arange(1, n_frames + 1))


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(acclaim_skeletons(), st.sampled_from(ORDERS))
def test_random_acclaim_skeletons_convert_exactly(tmp_path_factory, case, order):
    skel, motion = case
    (bvh_skel, bvh_motion), zeroed = _recorded(to_bvh, skel, motion, order=order)
    _assert_same_fk(skel, motion, bvh_skel, bvh_motion, 1e-11, bool(zeroed))
    path = tmp_path_factory.mktemp("a") / "a.bvh"
    path.write_text(format_bvh(skel, motion, order=order))
    (file_skel, file_motion), said = _recorded(load_bvh, path)
    assert not any("added to OFFSET (" in m for m in said)
    _assert_same_fk(skel, motion, file_skel, file_motion, 1e-11, bool(zeroed))


# --------------------------------------------------------------------------- the number reader

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
tokens = st.one_of(
    finite.map(repr),
    finite.map(lambda v: f"{v:.4f}"),
    finite.map(lambda v: f"{v:.6e}"),
    finite.map(lambda v: f"{v:.17g}"),
    st.floats(-1e6, 1e6).map(lambda v: f"{v:.{abs(hash(v)) % 10}f}"),
    st.integers(-(10**20), 10**20).map(str),
    st.from_regex(r"[+-]?[0-9]{0,9}\.?[0-9]{0,9}([eE][+-]?[0-9]{1,3})?", fullmatch=True),
    st.text(alphabet="0123456789.-+eE", min_size=1, max_size=12),
)


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.lists(tokens, max_size=8), min_size=1, max_size=20),
    st.sampled_from([" ", "\t", "  "]),
    st.sampled_from(["\n", "\r\n", "\r"]),
)
def test_number_reader_is_float_exactly(lines, sep, end):
    data = end.join(sep.join(line) for line in lines).encode()
    b = padded(data)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = parse_numbers(b)
    flat = [t for line in lines for t in line if t]
    assert got.values.size == len(flat)
    assert got.per_line.tolist() == [len([t for t in line if t]) for line in lines]
    bad = set(got.bad.tolist())
    for i, (t, v) in enumerate(zip(flat, got.values.tolist())):
        ok = bool(_NUMBER.fullmatch(t)) and math.isfinite(float(t))
        assert (i not in bad) == ok, t
        if ok:
            f = float(t)
            assert v == f and math.copysign(1, v) == math.copysign(1, f), (t, v, f)
    if flat:
        line, text = token_at(b, got, len(flat) - 1)
        assert text == flat[-1] and line == max(k for k, ln in enumerate(lines) if any(ln))


def test_number_reader_on_tokens_at_the_edges_of_its_pieces(monkeypatch):
    import ik_viewer.formats.bvh._numbers as numbers

    monkeypatch.setattr(numbers, "CHUNK_BYTES", 64)
    rng = np.random.default_rng(5)
    vals = rng.normal(0, 100, 3000)
    text = io.StringIO()
    for i, v in enumerate(vals):
        text.write(f"{v:.{i % 9}f}" + ("\r\n" if i % 7 == 6 else " " * (1 + i % 3)))
    text.write("x" * 1000 + " 1e999")  # a long token, a piece's end inside it, and one too large
    data = text.getvalue().encode()
    got = parse_numbers(padded(data))
    np.testing.assert_array_equal(got.values[:-2], [float(t) for t in data.split()[:-2]])
    assert got.bad.tolist() == [3000, 3001]
    assert got.per_line.sum() == 3002 and got.per_line.size == data.count(b"\n") + 1


# --------------------------------------------------------------------------- the frame line writer

magnitudes = st.sampled_from([0.0, 1e-7, 1e-3, 1.0, 30.0, 360.0, 1e5, 1e12, 1e16])


@st.composite
def columns(draw):
    """A block of frame values: each column of one magnitude, some rounded to a few decimals."""
    n_rows, n_cols = draw(st.integers(1, 6)), draw(st.integers(1, 5))
    out = np.zeros((n_rows, n_cols))
    for c in range(n_cols):
        scale = draw(magnitudes)
        col = np.array(draw(st.lists(st.floats(-1, 1), min_size=n_rows, max_size=n_rows))) * scale
        if draw(st.booleans()):
            col = np.round(col, draw(st.integers(0, 8)))
        out[:, c] = col
    return out


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(columns(), st.sampled_from([None, 0, 3, 6]))
def test_frame_lines_read_back_within_the_15th_digit_or_1e_18(values, decimals):
    lines = format_rows(values, decimals)
    assert len(lines) == values.shape[0]
    back = np.array([[float(t) for t in line.split(" ")] for line in lines])
    assert back.shape == values.shape
    size = np.abs(values).max(axis=0)
    if decimals is None:
        assert (np.abs(back - values) <= np.maximum(1.5e-14 * size, 5.1e-19)).all()  # 18 decimals at most
        for line in lines:  # the shortest form: no trailing zeros, no "-0", no lone point
            for t in line.split(" "):
                assert not t.startswith("-0") or t.startswith("-0.") or "e" in t, t
                assert not ("." in t and "e" not in t and (t.endswith("0") or t.endswith("."))), t
    else:
        fits = size * 10.0**decimals < 1e15  # rounded to the decimals (a tie may go either way)
        half = 0.5 * 10.0**-decimals * (1 + 1e-9) + 1e-15 * size
        assert (np.abs(back - values)[:, fits] <= half[fits]).all()
        for line in lines:
            for t, keep in zip(line.split(" "), fits):
                assert not keep or (len(t.split(".")[1]) if "." in t else 0) == decimals, t


def test_frame_lines_keep_the_numbers_they_were_read_with():
    rng = np.random.default_rng(11)
    written = np.round(rng.normal(0, 60, (200, 9)), 4)
    again = np.degrees(np.radians(written))  # what the model gives back
    assert format_rows(again) == [" ".join(f"{v:.15g}" for v in row) for row in written]
    assert format_rows(written, 6) == [" ".join(f"{v:.6f}" for v in row) for row in written]
    with pytest.raises(ik_viewer.IKViewerError, match="finite"):
        format_rows(np.array([[1.0, np.nan]]))
