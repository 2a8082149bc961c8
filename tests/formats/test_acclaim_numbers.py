"""Numbers in ASF and AMC files are ASCII decimals, as in BVH: what Python's ``float()`` also
accepts (``1_000``, Arabic-Indic or full-width digits, a no-break space glued to a number) is a
ParseError naming the file and the line, on the line reader's path and on the AMC's block path."""

from __future__ import annotations

import math
import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from samples import MINI_ASF, bvh_text

import ik_viewer
from ik_viewer import ParseError
from ik_viewer.formats._text import parse_float

# Tokens float() takes that are not numbers in any of our formats.
ODD = {
    "underscore": "1_000",
    "arabic-indic": "\u0661\u0662\u0663",
    "full-width": "\uff11\uff12",
    "trailing-nbsp": "40\u00a0",
    "nbsp-between": "40\u00a040",
    "infinity": "infinity",
}
FRAME = "{n}\nroot 1 2 3 10 20 30\nupper 5 6 7\nlower {v}\n"


def _amc(write, frames: int, bad_frame: int, token: str) -> tuple[ParseError, int]:
    skel = ik_viewer.load_asf(write("mini.asf", MINI_ASF))
    text = "".join(FRAME.format(n=n, v=token if n == bad_frame else "40") for n in range(1, frames + 1))
    path = write("bad.amc", ":DEGREES\n" + text)
    with pytest.raises(ParseError) as info:
        ik_viewer.load_amc(path, skel)
    assert info.value.path == str(path) and str(info.value).startswith(f"{path}:{info.value.line}: ")
    return info.value, 1 + 4 * bad_frame  # the bad frame's 'lower' line


@pytest.mark.parametrize("token", ODD.values(), ids=ODD.keys())
@pytest.mark.parametrize(
    ("frames", "bad_frame"),
    [(3, 1), (3, 3), (20_000, 15_000)],
    ids=["first-frame", "small-file-later-frame", "block-path"],
)
def test_amc_refuses_what_only_float_accepts(write, token, frames, bad_frame):
    e, line = _amc(write, frames, bad_frame, token)
    assert e.line == line and "lower rx" in e.message


def test_amc_still_reads_plain_decimals_in_every_shape(write):
    skel = ik_viewer.load_asf(write("mini.asf", MINI_ASF))
    values = ["40", "-4.5e+01", "+.5", "7.", "-0"]
    text = "".join(FRAME.format(n=n, v=v) for n, v in enumerate(values, 1))
    m = ik_viewer.load_amc(write("ok.amc", ":DEGREES\n" + text), skel)
    got = m.values[:, skel.bones[skel.find("lower")].dof_slice][:, 0]
    assert list(got) == pytest.approx([float(v) * 3.141592653589793 / 180 for v in values])


@pytest.mark.parametrize("token", ODD.values(), ids=ODD.keys())
@pytest.mark.parametrize(
    ("old", "field"),
    [("direction 1 0 0", "direction"), ("length 2", "length"), ("position 0 0 0", "root position")],
)
def test_asf_refuses_what_only_float_accepts(write, token, old, field):
    key, _, rest = old.partition(" ")
    new = f"{key} {token} {rest.partition(' ')[2]}".rstrip() if " " in rest else f"{key} {token}"
    text = MINI_ASF.replace(old, new, 1)
    path = write("bad.asf", text)
    with pytest.raises(ParseError) as info:
        ik_viewer.load_asf(path)
    line = next(i for i, s in enumerate(text.splitlines(), 1) if s.strip() == new.strip())
    assert info.value.line == line and str(info.value).startswith(f"{path}:{line}: ")
    assert field in info.value.message


@pytest.mark.parametrize("token", ["1_000", "\uff11\uff12", "90\u00a0"], ids=["underscore", "full-width", "nbsp"])
def test_asf_limits_refuse_them_on_continuation_lines_too(write, token):
    text = MINI_ASF.replace("           (-90 90)\n  end", f"           (-90 {token})\n  end", 1)
    path = write("bad.asf", text)
    with pytest.raises(ParseError) as info:
        ik_viewer.load_asf(path)
    assert info.value.line == next(i for i, s in enumerate(text.splitlines(), 1) if token in s)
    assert "limits" in info.value.message


def test_asf_limits_keep_inf(write):
    skel = ik_viewer.load_asf(write("inf.asf", MINI_ASF.replace("limits (0 150)", "limits (-inf INF)")))
    assert list(skel.bones[skel.find("lower")].limits[0]) == [float("-inf"), float("inf")]


@pytest.mark.parametrize("token", ["1_000", "\u0661", "2\u00a0"], ids=["underscore", "arabic-indic", "nbsp"])
def test_bvh_offsets_refuse_them_as_the_frame_lines_do(write, token):
    hierarchy = f"ROOT Hips\n{{\n  OFFSET 0 {token} 0\n  CHANNELS 3 Xposition Yposition Zposition\n}}"
    path = write("bad.bvh", bvh_text(hierarchy, ["0 0 0"]))
    with pytest.raises(ParseError) as info:
        ik_viewer.load_bvh(path)
    assert info.value.line == 4 and "OFFSET" in info.value.message


_GRAMMAR = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


@settings(max_examples=400, deadline=None)
@given(st.text(alphabet="0123456789+-.eE_infatyINF\u0661\uff11\u00a0", min_size=1, max_size=8), st.booleans())
def test_parse_float_takes_exactly_the_decimal_grammar(token, allow_inf):
    words = {"inf", "+inf", "-inf", "infinity", "+infinity", "-infinity"}
    expected = _GRAMMAR.fullmatch(token) is not None and math.isfinite(float(token))
    expected |= allow_inf and (token.lower() in words or (_GRAMMAR.fullmatch(token) is not None))
    try:
        value = parse_float(token, "f", 1, "x", allow_inf)
    except ParseError:
        assert not expected
    else:
        assert expected and value == float(token)
