"""A glTF character in the viewer and ``render``: its skinned mesh drawn, textured, posed live, picked by weight,
shown or hidden through the intent path.

The pixel tests draw on a real GL context (EGL) and judge what is drawn by measures that do not come from
the shader: pixels unlike the background, colours that only the texture has, and the vertices skinned on
the CPU by the core (:func:`~ik_viewer.formats.gltf.skin_positions`, which the interop module checks
against Blender) projected by the camera.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from cli_run import run
from samples import character_sample

from ik_viewer.formats.gltf import load_gltf
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.character import character_of, posed_vertices
from ik_viewer.viewer.controller import Controller
from ik_viewer.viewer.interaction import LEFT, Pointer
from ik_viewer.viewer.picking import pick_mesh_bone
from ik_viewer.viewer.render import renderer
from ik_viewer.viewer.render.damage import Damage, Triangles
from ik_viewer.viewer.render.offscreen import render_state, state_for_render
from ik_viewer.viewer.render.png import read_png
from ik_viewer.viewer.render.scene import BACKGROUND, GRID, build_scene

SIZE = (480, 480)
VP = Viewport(0, 0, *SIZE)
CHARACTERS = [
    "CesiumMan.glb",
    "KayKit_Mannequin/manny_med_mod.gltf",
    "VRoid_AnimeBoy/scene.gltf",
    "Kenney_platformer_character.glb",
]


def drawn(img: np.ndarray) -> np.ndarray:
    """Pixels unlike the background and brighter than the grid's lines: what a figure covers."""
    c = img.astype(int)
    return (np.abs(c - np.array(BACKGROUND[:3]) * 255).sum(axis=2) > 60) & ~_grid_like(c)


def _grid_like(c: np.ndarray) -> np.ndarray:
    grid = np.array(GRID[:3]) * 255
    background = np.array(BACKGROUND[:3]) * 255
    # The grid's anti-aliased lines blend GRID over the background: colours on that segment.
    d = grid - background
    k = np.clip(((c - background) @ d) / (d @ d), 0.0, 1.0)
    return np.abs(c - (background + k[..., None] * d)).max(axis=2) <= 6


MAGENTA = (1.0, 0.0, 1.0, 1.0)


def coverage(egl_ctx, state, monkeypatch) -> np.ndarray:
    """What the state draws over a magenta background with a magenta grid (a colour no mesh or bone here
    has): the pixels that are not magenta."""
    with monkeypatch.context() as m:
        m.setattr(renderer, "BACKGROUND", MAGENTA)
        m.setattr(renderer, "GRID", MAGENTA)
        img = render_state(egl_ctx, state, SIZE).astype(int)
    return np.abs(img - np.array(MAGENTA[:3]) * 255).sum(axis=2) > 24


def figure_pixels(egl_ctx, state, monkeypatch) -> int:
    """Pixels the figure covers: :func:`coverage`, less that of the same view with neither mesh nor bones."""
    shown = coverage(egl_ctx, state, monkeypatch).sum()
    mesh, bones = state.show_mesh, state.show_bones
    state.show_mesh = state.show_bones = False
    target = coverage(egl_ctx, state, monkeypatch).sum()
    state.show_mesh, state.show_bones = mesh, bones
    return int(shown - target)


def mesh_hits(state, covered: np.ndarray) -> float:
    """The share of the character's CPU-skinned vertices, projected by the camera, that land on drawn pixels
    (or next to one: a low-poly mesh's vertices are mostly on its silhouette)."""
    pose = build_scene(state).mesh
    assert pose is not None
    verts = np.concatenate([posed_vertices(pose, k) for k in range(len(pose.character.parts))])
    px = state.camera.project(verts, VP)[:, :2]
    inside = (px[:, 0] >= 1) & (px[:, 0] < SIZE[0] - 2) & (px[:, 1] >= 1) & (px[:, 1] < SIZE[1] - 2)
    assert inside.mean() > 0.99  # framed
    p = np.round(px[inside]).astype(int)
    m = covered
    near = m.copy()
    for dy, dx in ((0, 1), (0, -1), (1, 0), (-1, 0)):
        near |= np.roll(m, (dy, dx), axis=(0, 1))
    return float(near[p[:, 1], p[:, 0]].mean())


@pytest.fixture(scope="module")
def cesium():
    return character_sample("CesiumMan.glb")


@pytest.mark.parametrize("name", CHARACTERS)
def test_render_draws_the_mesh_at_least_two_and_a_half_times_the_bones_pixels(egl_ctx, name, monkeypatch):
    path = character_sample(name)
    state = state_for_render(str(path), None, size=SIZE)
    with_mesh = figure_pixels(egl_ctx, state, monkeypatch)
    bones = state_for_render(str(path), None, size=SIZE, mesh=False)
    bones.camera = state.camera  # the same view: only what is drawn differs
    bones_only = figure_pixels(egl_ctx, bones, monkeypatch)
    assert with_mesh >= 2.5 * bones_only, (name, with_mesh, bones_only)
    assert mesh_hits(state, coverage(egl_ctx, state, monkeypatch)) > 0.9  # the mesh is where its vertices are


def test_render_command_draws_the_mesh_and_bones_only_leaves_it_out(tmp_path, capsys, cesium):
    mesh, bones = tmp_path / "mesh.png", tmp_path / "bones.png"
    assert run(capsys, "render", cesium, "--out", mesh, "--size", "320x320")[0] == 0
    assert run(capsys, "render", cesium, "--out", bones, "--size", "320x320", "--bones-only")[0] == 0
    assert drawn(read_png(mesh)).sum() >= 2.5 * drawn(read_png(bones)).sum()


def test_the_texture_colours_are_drawn(egl_ctx, cesium):
    # CesiumMan's base colour is white; its texture paints green and blue stripes (and the logo).
    state = state_for_render(str(cesium), None, size=SIZE)
    assert state.character is not None and state.character.textures
    tex = state.character.textures[0].reshape(-1, 4).astype(int)
    green_in_texture = ((tex[:, 1] > tex[:, 0] + 40) & (tex[:, 1] > tex[:, 2] + 20)).mean()
    assert green_in_texture > 0.01

    def green(img: np.ndarray) -> int:
        c = img.astype(int)
        return int(((c[..., 1] > c[..., 0] + 40) & (c[..., 1] > c[..., 2] + 20)).sum())

    textured = render_state(egl_ctx, state, SIZE)
    plain = replace(state.character, parts=tuple(replace(p, texture=-1) for p in state.character.parts))
    state.character = plain
    untextured = render_state(egl_ctx, state, SIZE)
    assert green(textured) > 1000 and green(textured) > 5 * green(untextured)  # (the green target is in both)


def test_a_fifth_influence_is_drawn_by_the_program_of_eight(egl_ctx, cesium):
    # CesiumMan's vertices weigh on at most four joints: its parts are drawn by the program of four. The same
    # skinning written with each first weight halved into a fifth slot (the same joint) is drawn by the
    # program of eight, and must give the same image; read by the program of four (its second set left
    # out, the weights summing to a half) the mesh is drawn elsewhere: the check sees the second set.
    state = state_for_render(str(cesium), None, size=SIZE)
    character = state.character
    assert character is not None and {p.influences for p in character.parts} == {4}
    four = render_state(egl_ctx, state, SIZE)

    def halved(part, influences: int):  # type: ignore[no-untyped-def]
        v = part.vertices.copy()
        v[:, 12] = v[:, 8]  # joints1.x = joints0.x
        v[:, 16] /= 2  # weights0.x
        v[:, 20] = v[:, 16]  # weights1.x
        return replace(part, vertices=v, influences=influences)

    drawn_apart = {}
    for n in (8, 4):
        state.character = replace(character, parts=tuple(halved(p, n) for p in character.parts))
        drawn_apart[n] = (render_state(egl_ctx, state, SIZE) != four).any(axis=2).sum()
    assert drawn_apart[8] <= 0.001 * SIZE[0] * SIZE[1], drawn_apart
    assert drawn_apart[4] > 1000, drawn_apart


def test_a_part_is_drawn_by_eight_influences_only_where_a_vertex_weighs_on_a_fifth(cesium):
    skeleton, _, info = load_gltf(cesium, meshes=True)
    prim = info.meshes[0]
    assert prim.joints is not None and prim.weights is not None and prim.joints.shape[1] == 4
    zeros = np.zeros_like(prim.weights)
    padded = replace(prim, joints=np.hstack([prim.joints, prim.joints]), weights=np.hstack([prim.weights, zeros]))
    fifth = zeros.copy()
    fifth[7, 0] = 0.25  # one vertex weighs on a fifth joint
    five = replace(padded, weights=np.hstack([prim.weights, fifth]))
    counts = []
    for meshes in ((prim,), (padded,), (five,)):
        character = character_of(skeleton, replace(info, meshes=meshes))
        assert character is not None
        counts.append(character.parts[0].influences)
    assert counts == [4, 4, 8]  # JOINTS_1 all zero weights: four


def test_the_mesh_follows_a_drag_and_a_frame(egl_ctx, cesium, monkeypatch):
    state = state_for_render(str(cesium), None, size=SIZE)
    c = Controller(state, VP)
    before = coverage(egl_ctx, c.state, monkeypatch)
    assert mesh_hits(c.state, before) > 0.9
    # A drag: the target moved, the chain solved towards it every frame (as the window does).
    c.apply(it.BeginDrag())
    start = c.state.target.copy()
    for k in range(1, 6):
        c.apply(it.SetTarget(tuple(start + np.array([0.06, 0.08, 0.1]) * k)))
        c.tick(1 / 60)
    c.apply(it.EndDrag())
    dragged = coverage(egl_ctx, c.state, monkeypatch)
    assert (dragged != before).sum() > 500  # the arm moved on screen
    assert mesh_hits(c.state, dragged) > 0.9  # drawn where its skinned vertices went
    c.apply(it.SetFrame(len(c.state.motion) // 2))  # another frame of the walk
    walked = coverage(egl_ctx, c.state, monkeypatch)
    assert (walked != dragged).sum() > 500
    assert mesh_hits(c.state, walked) > 0.9


def test_show_mesh_and_show_bones_go_through_the_intents(cesium):
    state = state_for_render(str(cesium), None, size=SIZE)
    c = Controller(state, VP)
    scene = build_scene(c.state)
    assert scene.mesh is not None and len(scene.capsule_bones) > 0
    c.apply(it.ShowBones(False))
    scene = build_scene(c.state)
    assert not c.state.show_bones and scene.mesh is not None and len(scene.capsules) == 0
    assert len(scene.spheres) == 1  # the target alone: no joints
    c.apply(it.ShowMesh(False))
    c.apply(it.ShowBones(True))
    scene = build_scene(c.state)
    assert not c.state.show_mesh and scene.mesh is None and len(scene.capsule_bones) > 0


def test_show_mesh_and_show_bones_are_drawn_apart(egl_ctx, cesium, monkeypatch):
    state = state_for_render(str(cesium), None, size=SIZE)
    c = Controller(state, VP)
    both = render_state(egl_ctx, c.state, SIZE)
    c.apply(it.ShowBones(False))
    mesh = render_state(egl_ctx, c.state, SIZE)
    c.apply(it.ShowMesh(False))
    nothing = render_state(egl_ctx, c.state, SIZE)
    c.apply(it.ShowBones(True))
    bones = render_state(egl_ctx, c.state, SIZE)
    assert (both != mesh).any(axis=2).sum() > 300  # the bones show over the mesh
    assert drawn(nothing).sum() < 0.1 * drawn(bones).sum()  # the target alone
    bones_cover = coverage(egl_ctx, c.state, monkeypatch).sum()  # the bones alone
    c.apply(it.ShowMesh(True))
    c.apply(it.ShowBones(False))
    assert coverage(egl_ctx, c.state, monkeypatch).sum() > 2.5 * bones_cover  # the mesh alone


def heavy_points(pose, count: int) -> list[tuple[np.ndarray, int]]:
    """Up to ``count`` posed triangle centroids, facing the eye with nothing in front, whose three corners
    give one joint more than half their weight (so it weighs most anywhere on the triangle): ``(point, its bone)``."""
    prim = pose.character.parts[0].primitive
    binding = pose.character.binding
    w, j = prim.weights, prim.joints
    top = j[np.arange(len(j)), np.argmax(w, axis=1)]
    tri = prim.triangles
    good = np.flatnonzero(
        (w[tri].max(axis=2) > 0.5).all(axis=1) & (top[tri[:, 0]] == top[tri[:, 1]]) & (top[tri[:, 1]] == top[tri[:, 2]])
    )
    verts = posed_vertices(pose, 0)
    eye = pose_eye[0]
    out = []
    for t in good[np.linspace(0, len(good) - 1, 4 * count).astype(int)]:
        point = verts[tri[t]].mean(axis=0)
        d = point - eye
        hit = pick_mesh_bone(eye, d / np.linalg.norm(d), pose)
        if hit is not None and abs(hit[1] - np.linalg.norm(d)) < 1e-6 * 1e3:  # this triangle is the first hit
            out.append((point, int(binding.bones[binding.skins[0][top[tri[t, 0]]]])))
    return out[:count]


pose_eye: list[np.ndarray] = []


def test_a_click_on_the_mesh_picks_the_bone_that_weighs_most_there(cesium):
    state = state_for_render(str(cesium), None, size=SIZE)
    pose = build_scene(state).mesh
    eye = state.camera.eye
    pose_eye[:] = [eye]
    points = heavy_points(pose, 40)
    assert len(points) >= 20
    bones = {bone for _, bone in points}
    assert len(bones) >= 5  # many parts of the body
    for point, bone in points:
        d = point - eye
        hit = pick_mesh_bone(eye, d / np.linalg.norm(d), pose)
        assert hit is not None and hit[0] == bone
    assert pick_mesh_bone(eye, -state.camera.forward, pose) is None  # a ray away from it misses


def test_a_click_through_the_pointer_on_the_mesh_sets_the_effector(cesium):
    state = state_for_render(str(cesium), None, size=SIZE)
    c = Controller(state, VP)
    c.apply(it.ShowBones(False))  # only the mesh to click
    scene = build_scene(c.state)
    pose_eye[:] = [c.state.camera.eye]
    clicks = 0
    for point, bone in heavy_points(scene.mesh, 10):
        px, py = c.state.camera.project(point[None], VP)[0, :2]
        pointer = Pointer()
        assert pointer.press(LEFT, px, py, False, c.state, scene, VP) == []
        assert pointer.release(LEFT, px, py) == [it.SetEffector(c.state.skeleton.bones[bone].name)]
        clicks += 1
    assert clicks >= 5


def test_the_partial_redraw_damages_the_mesh_where_it_moves(cesium):
    state = state_for_render(str(cesium), None, size=SIZE)
    c = Controller(state, VP)
    damage = Damage()
    panel = Triangles(np.zeros(0, dtype=np.uint64), np.zeros((0, 4), dtype=np.float32))
    damage.frame(build_scene(c.state), c.state.camera, VP, panel, SIZE)
    assert damage.frame(build_scene(c.state), c.state.camera, VP, panel, SIZE) == []  # nothing changed
    c.apply(it.SetFrame(len(c.state.motion) // 2))
    scene = build_scene(c.state)
    boxes = damage.frame(scene, c.state.camera, VP, panel, SIZE)
    assert boxes
    verts = np.concatenate([posed_vertices(scene.mesh, k) for k in range(len(scene.mesh.character.parts))])
    px = c.state.camera.project(verts, VP)[:, :2]
    covered = np.zeros(len(px), dtype=bool)
    for x0, y0, x1, y1 in boxes:
        covered |= (px[:, 0] >= x0) & (px[:, 0] <= x1) & (px[:, 1] >= y0) & (px[:, 1] <= y1)
    assert covered.all()  # every vertex where it is now is redrawn
