"""Offscreen GL through EGL: shaders compile, and pixels land where the Python maths says.

No golden images: every expected pixel position comes from the camera's own
projection, and every expected colour from the scene's colours and the
shaders' lighting formula (colour * (ambient + (1 - ambient) * n.v)).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ik_viewer import load_amc, load_asf
from ik_viewer.resources import default_motion_path, default_skeleton_path, shader_dir
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.controller import Controller, build_state, option_intents
from ik_viewer.viewer.render.scene import BACKGROUND, LOCKED, TARGET, build_scene

moderngl = pytest.importorskip("moderngl")

from ik_viewer.viewer.render.offscreen import render_scene, render_state, state_for_render  # noqa: E402
from ik_viewer.viewer.render.png import read_png  # noqa: E402
from ik_viewer.viewer.render.renderer import AMBIENT, Renderer  # noqa: E402
from ik_viewer.viewer.render.shaders import (  # noqa: E402
    PROGRAMS,
    ShaderError,
    expand_includes,
    load_program,
    shader_path,
    stage_sources,
)

SIZE = (640, 400)
VP = Viewport(0, 0, *SIZE)


def rgb8(c: tuple[float, ...]) -> np.ndarray:
    return np.round(np.asarray(c[:3]) * 255).astype(int)


BG = rgb8(BACKGROUND)


@pytest.fixture(scope="module")
def humanoid():  # type: ignore[no-untyped-def]
    skel = load_asf(default_skeleton_path())
    return skel, load_amc(default_motion_path(), skel)


def make_state(humanoid, target=None):  # type: ignore[no-untyped-def]
    skel, motion = humanoid
    c = Controller(build_state(skel, str(default_skeleton_path()), motion, None, viewport=VP), VP)
    c.apply_all([*option_intents(target=target), it.FrameAll()], strict=True)  # framed with the target
    return c.state


# -- shaders ---------------------------------------------------------------------------------
PROGRAM_FILES = sorted(PROGRAMS)


def included_files(name: str) -> set[str]:
    """Names of the files that program NAME includes, directly or not."""
    path = shader_path(name)
    _, origin = expand_includes(path.read_text(encoding="utf-8"), path)
    return {Path(f).stem for f, _ in origin} - {name}


def test_every_shader_file_is_a_program_or_included_by_one() -> None:
    files = sorted(p.stem for p in shader_dir().glob("*.glsl"))
    included = set().union(*(included_files(name) for name in PROGRAM_FILES))
    assert files == sorted(set(PROGRAM_FILES) | included)
    # The mesh programs share one fragment stage, and every lit program one headlight.
    assert included_files("capsule") == {"capsule_frame", "lit", "headlight"}
    assert included_files("sphere") == {"lit", "headlight"}
    assert included_files("impostor") == {"capsule_frame", "headlight"}


@pytest.mark.parametrize("name", PROGRAM_FILES)
def test_every_shader_compiles_and_links(egl_ctx, name: str) -> None:  # type: ignore[no-untyped-def]
    prog = load_program(egl_ctx, name)
    try:
        # Every uniform the program (and what it includes) declares is active: the
        # renderer writes each one, so a stage that dropped one would break drawing.
        path = shader_dir() / f"{name}.glsl"
        source, _ = expand_includes(path.read_text(), path)
        declared = set(re.findall(r"^\s*uniform\s+\w+\s+(\w+)", source, re.MULTILINE))
        assert declared and declared <= set(prog)
    finally:
        prog.release()


def test_stages_are_selected_by_defines_and_keep_line_numbers() -> None:
    src = "// comment\n#version 330 core\n#if defined VERTEX_SHADER\nvoid main() {}\n#endif\n"
    stages = stage_sources(src)
    assert set(stages) == {"vertex_shader"}
    vs = stages["vertex_shader"].splitlines()
    assert vs[0] == "#version 330 core" and vs[1] == "#define VERTEX_SHADER" and vs[2] == "#line 1"
    assert vs[3:] == ["// comment", "", "#if defined VERTEX_SHADER", "void main() {}", "#endif"]
    # Blank lines right before #version stay, so the numbers still match.
    vs = stage_sources("\n\n" + src[src.index("#version") :])["vertex_shader"].splitlines()
    assert vs[3:7] == ["", "", "", "#if defined VERTEX_SHADER"]
    with pytest.raises(ShaderError, match="no #version"):
        stage_sources("void main() {}")


INCLUDING = (
    "#version 330 core\n"  # 1
    "#if defined VERTEX_SHADER\n"  # 2
    "void main() { gl_Position = vec4(0.0); }\n"  # 3
    "#endif\n"  # 4
    "#if defined FRAGMENT_SHADER\n"  # 5
    '#include "frag.glsl"\n'  # 6
    "#endif\n"  # 7
)


def test_includes_are_expanded_with_each_line_traced_to_its_file(tmp_path: Path) -> None:
    (tmp_path / "frag.glsl").write_text('out vec4 c;\n#include "colour.glsl"  // nested\nvoid main() { c = C; }\n')
    (tmp_path / "colour.glsl").write_text("const vec4 C = vec4(1.0);\n")
    main, frag, colour = (str(tmp_path / f) for f in ("main.glsl", "frag.glsl", "colour.glsl"))
    text, origin = expand_includes(INCLUDING, tmp_path / "main.glsl")
    assert text.split("\n")[5:9] == ["out vec4 c;", "const vec4 C = vec4(1.0);", "void main() { c = C; }", "#endif"]
    assert len(origin) == len(text.split("\n"))
    assert origin[4:9] == [(main, 5), (frag, 1), (colour, 1), (frag, 3), (main, 7)]
    # Without includes nothing changes.
    plain = "#version 330 core\nvoid main() {}\n"
    assert expand_includes(plain, tmp_path / "p.glsl") == (plain, [(str(tmp_path / "p.glsl"), n) for n in (1, 2, 3)])


@pytest.mark.parametrize(
    ("files", "message"),
    [
        ({}, "main.glsl:6: cannot read shader"),
        ({"frag.glsl": '#include "frag.glsl"\n'}, "frag.glsl:1: frag.glsl includes itself"),
        ({"frag.glsl": "\n#version 330 core\n"}, "frag.glsl:2: an included file has no #version line"),
        ({"frag.glsl": "#include <x.glsl>\n"}, 'frag.glsl:1: expected #include "FILE"'),
    ],
)
def test_bad_includes_name_the_file_and_line(tmp_path: Path, files: dict[str, str], message: str) -> None:
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    with pytest.raises(ShaderError, match=re.escape(message)):
        expand_includes(INCLUDING, tmp_path / "main.glsl")


@pytest.mark.parametrize(
    ("files", "where"),
    [
        # A program of one file.
        (
            {
                "broken.glsl": "#version 330 core\n#if defined VERTEX_SHADER\nvoid main() {\n  gl_Position = oops;\n}\n"
                "#endif\n#if defined FRAGMENT_SHADER\nout vec4 c;\nvoid main() { c = vec4(1.0); }\n#endif\n"
            },
            "broken.glsl:4:",
        ),
        # An error in the included file names that file and its own line (not line 9 of the whole).
        ({"main.glsl": INCLUDING, "frag.glsl": "out vec4 c;\n\nvoid main() {\n  c = oops;\n}\n"}, "frag.glsl:4:"),
        # An error after the include names the including file's own line (not line 8 of the whole).
        (
            {
                "main.glsl": INCLUDING.removesuffix("#endif\n") + "float f() { return oops; }\n#endif\n",
                "frag.glsl": "out vec4 c;\nvoid main() { c = vec4(1.0); }\n",
            },
            "main.glsl:7:",
        ),
    ],
    ids=["one-file", "in-an-included-file", "after-an-included-file"],
)
def test_a_compile_error_names_the_right_file_and_line(  # type: ignore[no-untyped-def]
    egl_ctx, tmp_path: Path, monkeypatch, files: dict[str, str], where: str
) -> None:
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    monkeypatch.setattr("ik_viewer.viewer.render.shaders.shader_dir", lambda: tmp_path)
    with pytest.raises(ShaderError) as e:
        load_program(egl_ctx, next(iter(files)).removesuffix(".glsl"))  # the first file is the program
    assert f"{tmp_path / where}" in str(e.value)
    assert "oops" in str(e.value)
    _ = egl_ctx.error


# -- pixels ----------------------------------------------------------------------------------
def test_skeleton_is_drawn_where_its_bones_project(egl_ctx, humanoid) -> None:  # type: ignore[no-untyped-def]
    state = make_state(humanoid)
    img = render_state(egl_ctx, state, SIZE).astype(int)
    assert img.shape == (SIZE[1], SIZE[0], 3)
    assert np.abs(img[2, 2] - BG).max() <= 2  # a corner is background
    scene = build_scene(state)
    mids = (scene.capsules[:, 0:3] + scene.capsules[:, 3:6]) / 2
    a_px = state.camera.project(scene.capsules[:, 0:3], VP)[:, :2]
    b_px = state.camera.project(scene.capsules[:, 3:6], VP)[:, :2]
    lengths_px = np.linalg.norm(a_px - b_px, axis=1)
    hits = 0
    checked = 0
    for mid, length in zip(mids, lengths_px):
        if length < 8:  # too short to have a clear middle
            continue
        x, y = np.round(state.camera.project(mid, VP)[:2]).astype(int)
        checked += 1
        patch = img[y - 1 : y + 2, x - 1 : x + 2].reshape(-1, 3)
        if np.abs(patch - BG).max(axis=1).max() > 40:
            hits += 1
    assert checked >= 15 and hits == checked
    # The body covers a plausible area, not the whole image.
    fg = np.abs(img - BG).max(axis=2) > 40
    assert 0.005 < fg.mean() < 0.3


def test_target_colour_is_at_its_projected_position(egl_ctx, humanoid) -> None:  # type: ignore[no-untyped-def]
    skel, _ = humanoid
    # A target well away from the body, so nothing covers it.
    state = make_state(humanoid, target=(-30.0, 25.0, 10.0))
    img = render_state(egl_ctx, state, SIZE).astype(int)
    scene = build_scene(state)
    cx, cy, _ = state.camera.project(scene.target, VP)
    # The sphere's centre faces the eye (n.v = 1): its pixel is the plain target colour.
    centre = img[int(round(cy)), int(round(cx))]
    assert np.abs(centre - rgb8(TARGET)).max() <= 6
    # All target-coloured pixels form a disc centred on the projection, of the projected radius.
    hue = (img[:, :, 1] > 100) & (img[:, :, 1] > 2 * img[:, :, 0]) & (img[:, :, 1] > 2 * img[:, :, 2])
    ys, xs = np.nonzero(hue)
    assert xs.size > 20
    assert xs.mean() + 0.5 == pytest.approx(cx, abs=1.0)
    assert ys.mean() + 0.5 == pytest.approx(cy, abs=1.0)
    depth = float((scene.target - state.camera.eye) @ state.camera.forward)
    r_px = scene.target_radius * state.camera.pixels_per_unit(depth, VP)
    assert np.sqrt(xs.size / np.pi) == pytest.approx(r_px, rel=0.2)


def test_locked_bones_are_drawn_in_the_lock_colour(egl_ctx, humanoid) -> None:  # type: ignore[no-untyped-def]
    state = make_state(humanoid)
    Controller(state, VP).apply(it.AddLocks((("lfemur", ()),)), strict=True)  # every DOF
    img = render_state(egl_ctx, state, SIZE).astype(int)
    scene = build_scene(state)
    row = int(np.flatnonzero(scene.capsule_bones == state.skeleton.index("lfemur"))[0])
    mid = (scene.capsules[row, 0:3] + scene.capsules[row, 3:6]) / 2
    x, y = np.round(state.camera.project(mid, VP)[:2]).astype(int)
    patch = img[y - 1 : y + 2, x - 1 : x + 2].reshape(-1, 3)
    # Lit, so darker than the base colour, but blue-dominant like LOCKED and unlike every other bone colour.
    best = patch[np.argmax(patch[:, 2])]
    assert best[2] > best[0] + 60 and best[2] > best[1] + 30
    assert best[2] <= rgb8(LOCKED)[2] + 2


def test_renderer_resources_are_released(egl_ctx, humanoid) -> None:  # type: ignore[no-untyped-def]
    state = make_state(humanoid)
    r = Renderer(egl_ctx)
    render_state(egl_ctx, state, SIZE, renderer=r)
    objs = [r.impostors.prog, r.impostors.vao, r.impostors.inst.buffer, r.grid_vbo, r.lines_buf.buffer]
    r.release()
    assert all(type(o.mglo).__name__ == "InvalidObject" for o in objs)


@pytest.mark.gl
def test_render_command_writes_the_png(tmp_path: Path) -> None:
    out = tmp_path / "shot.png"
    cmd = [
        sys.executable,
        "-m",
        "ik_viewer",
        "render",
        "--target",
        "-30",
        "25",
        "10",
        "--out",
        str(out),
        "--size",
        "320x200",
    ]
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}  # needs no display
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=60, env=env)
    if r.returncode == 2 and "EGL" in r.stderr:
        pytest.skip(r.stderr.strip())
    assert r.returncode == 0, r.stderr
    img = read_png(out).astype(int)
    assert img.shape == (200, 320, 3)
    # Same scene as drawn in-process: the target is where the maths puts it.
    state = state_for_render(None, None, None, (-30.0, 25.0, 10.0), (320, 200))
    cx, cy, _ = state.camera.project(state.target * state.scale, Viewport(0, 0, 320, 200))
    assert np.abs(img[int(round(cy)), int(round(cx))] - rgb8(TARGET)).max() <= 8
    assert np.abs(img[1, 1] - BG).max() <= 2


def test_render_command_reports_bad_input_in_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.asf"
    bad.write_text(":version 1.10\n:root\n  order TX\n  nonsense\n")
    cmd = [sys.executable, "-m", "ik_viewer", "render", str(bad), "--out", str(tmp_path / "x.png")]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stderr.startswith("error: ") and "bad.asf" in r.stderr and "Traceback" not in r.stderr


# -- anti-aliasing ---------------------------------------------------------------------------
def coverage_column(egl_ctx, monkeypatch, antialias: bool, shift_px: float = 0.0):  # type: ignore[no-untyped-def]
    """One white capsule across the middle of the image, unlit (ambient 1): each pixel is
    background + coverage * (white - background). Returns the middle column's coverage and
    the capsule's projected radius and centre row (pixels)."""
    from ik_viewer.viewer.camera import OrbitCamera
    from ik_viewer.viewer.render import renderer as renderer_module
    from ik_viewer.viewer.render.scene import SceneData

    monkeypatch.setattr(renderer_module, "AMBIENT", 1.0)
    camera = OrbitCamera(center=(0.0, 1.0, 0.0), distance=2.0, yaw=0.0, pitch=0.0)
    ppu = camera.pixels_per_unit(2.0, VP)
    y = 1.0 + shift_px / ppu
    caps = np.array([[-0.6, y, 0.0, 0.6, y, 0.0, 0.05, 1.0, 1.0, 1.0, 1.0]], dtype=np.float32)
    scene = SceneData(
        caps, np.zeros(1, np.int64), np.zeros((0, 8), np.float32), np.zeros((0, 6), np.float32), -50.0, np.zeros(3), 0.0
    )
    r = Renderer(egl_ctx, antialias=antialias)
    try:
        img = render_scene(egl_ctx, scene, camera, SIZE, r)
    finally:
        r.release()
    column = img[:, SIZE[0] // 2].astype(float)
    cov = ((column - BG) / (255.0 - BG)).mean(axis=1)
    centre_row = camera.project(np.array([0.0, y, 0.0]), VP)[1]
    return cov, 0.05 * ppu, centre_row


@pytest.mark.parametrize("shift_px", [0.0, 0.3])
def test_capsule_silhouette_has_fractional_coverage(egl_ctx, monkeypatch, shift_px: float) -> None:  # type: ignore[no-untyped-def]
    cov, r_px, centre = coverage_column(egl_ctx, monkeypatch, antialias=True, shift_px=shift_px)
    assert cov.min() > -0.02 and cov.max() < 1.02
    partial = np.flatnonzero((cov > 0.03) & (cov < 0.97))
    # Both edges blend: a pixel or two of fractional coverage at each, none inside.
    top, bottom = partial[partial < centre], partial[partial > centre]
    assert 1 <= top.size <= 2 and 1 <= bottom.size <= 2
    assert np.all(cov[int(np.ceil(centre - r_px + 1)) : int(np.floor(centre + r_px - 1))] > 0.97)
    # The coverage adds up to the projected diameter: the edges are where the geometry puts them.
    assert cov.sum() == pytest.approx(2 * r_px, abs=0.35)


def test_plain_meshes_have_hard_edges(egl_ctx, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    cov, r_px, _ = coverage_column(egl_ctx, monkeypatch, antialias=False)
    assert np.all((cov < 0.03) | (cov > 0.97))
    assert cov.sum() == pytest.approx(2 * r_px, abs=1.5)  # a polygon: close, not exact


def test_impostor_and_mesh_pictures_agree(egl_ctx, humanoid) -> None:  # type: ignore[no-untyped-def]
    """The anti-aliased scene is the plain one with smoother edges: the same pixels are covered."""
    state = make_state(humanoid, target=(-30.0, 25.0, 10.0))
    plain_r = Renderer(egl_ctx, antialias=False)
    try:
        plain = render_state(egl_ctx, state, SIZE, renderer=plain_r).astype(int)
    finally:
        plain_r.release()
    smooth = render_state(egl_ctx, state, SIZE).astype(int)
    fg_plain = np.abs(plain - BG).max(axis=2) > 40
    fg_smooth = np.abs(smooth - BG).max(axis=2) > 40
    assert (fg_plain != fg_smooth).mean() < 0.002
    # And the smooth one has blended edge pixels the plain one lacks.
    faint = lambda img: ((np.abs(img - BG).max(axis=2) > 6) & (np.abs(img - BG).max(axis=2) <= 40)).sum()  # noqa: E731
    assert faint(smooth) > faint(plain)


def test_a_translucent_sphere_blends_over_what_is_behind(egl_ctx) -> None:  # type: ignore[no-untyped-def]
    """Rows with alpha below 1 (a ghost skeleton, say) are drawn blended, after the opaque ones."""
    from ik_viewer.viewer.camera import OrbitCamera
    from ik_viewer.viewer.render.scene import SceneData

    camera = OrbitCamera(center=(0.0, 1.0, 0.0), distance=2.0, yaw=0.0, pitch=0.0)
    # An opaque red capsule across the middle, a half-transparent white sphere in front of it.
    caps = np.array([[-0.6, 1.0, -0.2, 0.6, 1.0, -0.2, 0.05, 1.0, 0.0, 0.0, 1.0]], dtype=np.float32)
    sph = np.array([[0.0, 1.0, 0.2, 0.1, 1.0, 1.0, 1.0, 0.5]], dtype=np.float32)
    scene = SceneData(caps, np.zeros(1, np.int64), sph, np.zeros((0, 6), np.float32), -50.0, np.zeros(3), 0.0)
    r = Renderer(egl_ctx)
    try:
        img = render_scene(egl_ctx, scene, camera, SIZE, r).astype(int)
    finally:
        r.release()
    cx, cy = SIZE[0] // 2, SIZE[1] // 2
    # The sphere's centre faces the eye (lit = 1): half white over the red capsule, half white over the background.
    assert np.abs(img[cy, cx] - np.round(0.5 * 255 + 0.5 * np.array([255, 0, 0]))).max() <= 3
    above = cy - 20  # inside the sphere's disc, off the capsule
    n_z = np.sqrt(1 - (20 / (0.1 * camera.pixels_per_unit(1.8, VP))) ** 2)  # the normal faces the eye this much there
    lit = AMBIENT + (1 - AMBIENT) * n_z
    assert np.abs(img[above, cx] - (0.5 * 255 * lit + 0.5 * BG)).max() <= 6
