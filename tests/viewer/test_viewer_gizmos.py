"""Gizmos: the maths they rely on (DOF axes, axis-angle, view angles), FK posing through the controller,
and ImGuizmo driven with imgui's own mouse input, headless, through the panel's intent path."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_viewer_panel import VP, H, Harness, W, make

from ik_viewer.model.fk import bone_frames, dof_axes_world
from ik_viewer.model.rotations import axis_rotation, rotation_log
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import OrbitCamera, view_angles
from ik_viewer.viewer.controller import Controller


def rodrigues(w: np.ndarray) -> np.ndarray:
    a = float(np.linalg.norm(w))
    if a == 0:
        return np.eye(3)
    k = w / a
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(a) * K + (1 - math.cos(a)) * K @ K


def test_dof_axes_are_the_angular_jacobian_by_finite_differences(cmu_walk) -> None:  # type: ignore[no-untyped-def]
    skel, motion = cmu_walk
    values = motion.values[40]
    frames = bone_frames(skel, values)
    h = 1e-6
    for name in ("root", "lhumerus", "rfemur", "lowerback", "lradius", "head"):
        b = skel.bone(name)
        axes = dof_axes_world(skel, frames, values, b.index)
        rot = [k for k, d in enumerate(b.dofs) if d.startswith("r")]
        assert axes.shape == (len(rot), 3)
        for j, k in enumerate(rot):
            v = values.copy()
            v[b.dof_start + k] += h
            G1 = bone_frames(skel, v).G_world_bone[b.index]
            w = rotation_log(G1 @ frames.G_world_bone[b.index].T) / h
            np.testing.assert_allclose(w, axes[j], atol=1e-5, err_msg=f"{name} {b.dofs[k]}")


def test_rotation_log_inverts_rodrigues_everywhere() -> None:
    r = np.random.default_rng(3)
    for _ in range(300):
        axis = r.normal(size=3)
        axis /= np.linalg.norm(axis)
        for angle in (r.uniform(0, math.pi), 1e-9, 1e-4, math.pi - 1e-9, math.pi):
            w = rotation_log(rodrigues(axis * angle))
            R = rodrigues(w)
            np.testing.assert_allclose(R, rodrigues(axis * angle), atol=1e-7)
            assert np.linalg.norm(w) <= math.pi + 1e-12
    np.testing.assert_allclose(rotation_log(axis_rotation("y", 0.3)), [0, 0.3, 0], atol=1e-15)


@pytest.mark.parametrize(("yaw", "pitch"), [(0.0, 0.2), (2.5, -0.7), (-1.0, 1.3), (math.pi - 0.01, 0.0)])
def test_view_angles_read_an_orbit_camera_back(yaw: float, pitch: float) -> None:
    cam = OrbitCamera(center=np.array([1.0, 2.0, 3.0]), yaw=yaw, pitch=pitch)
    got = view_angles(cam.view_matrix())
    assert got == pytest.approx((yaw, pitch), abs=1e-9)


@pytest.fixture
def lhumerus_ctl(cmu_ctl: Controller) -> Controller:
    """CMU subject 7's walk with the left upper arm as the effector."""
    cmu_ctl.apply(it.SetEffector("lhumerus"))
    return cmu_ctl


def test_rotate_bone_turns_only_its_free_dofs_within_limits_and_is_one_step(lhumerus_ctl: Controller) -> None:
    c = lhumerus_ctl
    skel = c.state.skeleton
    b = skel.bone("lhumerus")
    before = c.state.pose.values.copy()
    depth = c.state.undo_depth
    axes = dof_axes_world(skel, c.state.frames, before, b.index)
    c.apply(it.RotateBone("lhumerus", tuple(axes[1] * 0.1)))  # about its second DOF's axis
    after = c.state.pose.values
    changed = np.flatnonzero(after != before)
    assert set(changed) <= set(range(b.dof_start, b.dof_start + len(b.dofs)))
    np.testing.assert_allclose(after[b.dof_start : b.dof_start + 3] - before[b.dof_start : b.dof_start + 3],
                               [0, 0.1, 0], atol=1e-9)  # fmt: skip
    np.testing.assert_allclose(c.state.target, c.state.effector_position)  # the target follows the bone
    assert c.state.undo_depth == depth + 1
    c.apply(it.SetLock("lhumerus", b.dofs[1], True))
    locked_value = c.state.pose.values[b.dof_start + 1]
    c.apply(it.RotateBone("lhumerus", tuple(axes[1] * 0.2 + axes[0] * 0.05)))
    assert c.state.pose.values[b.dof_start + 1] == locked_value  # locked: never turned
    for _ in range(40):  # far past the limits: they hold
        c.apply(it.RotateBone("lhumerus", tuple(axes[0] * 0.5)))
    v = c.state.pose.values[b.dof_slice]
    assert np.all(v >= b.limits[:, 0] - 1e-12) and np.all(v <= b.limits[:, 1] + 1e-12)
    while c.state.undo_depth > depth:
        c.apply(it.Undo())
    np.testing.assert_array_equal(c.state.pose.values, before)


def test_rotating_a_bone_with_every_dof_locked_is_an_error(lhumerus_ctl: Controller) -> None:
    c = lhumerus_ctl
    c.apply(it.AddLocks((("lhumerus", ()),)))
    before = c.state.pose.values.copy()
    c.apply(it.RotateBone("lhumerus", (0.1, 0.0, 0.0)))
    assert "no free rotation DOF" in (c.state.error or "")
    np.testing.assert_array_equal(c.state.pose.values, before)


class GizmoHarness(Harness):
    """The panel harness, with the scene's gizmos drawn each frame as the window draws them."""

    def __init__(self, controller: Controller, probe) -> None:  # type: ignore[no-untyped-def]
        super().__init__(controller, probe)
        from ik_viewer.viewer.gizmos import Gizmos

        self.gizmos = Gizmos()
        self.sent: list[it.Intent] = []

    def frame(self) -> list[it.Intent]:
        from imgui_bundle import imgui

        io = imgui.get_io()
        io.delta_time = 1 / 60
        imgui.new_frame()
        out = self.panel.draw(self.c.state, W, H)
        out += self.gizmos.draw(self.c.state, VP)
        imgui.render()
        self.c.apply_all(out)
        self.sent += out
        return out


def axis_handle(h: GizmoHarness, world_dir: np.ndarray, op) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    """A pixel on the gizmo's arrow along ``world_dir`` that ImGuizmo says is that handle."""
    from imgui_bundle import imgui, imguizmo

    s = h.c.state
    p = s.target * s.scale
    c0 = s.camera.project(p, VP)[:2]
    c1 = s.camera.project(p + world_dir * 0.01, VP)[:2]
    d = (c1 - c0) / np.linalg.norm(c1 - c0)
    io = imgui.get_io()
    for r in range(12, 200, 3):
        x, y = c0 + d * r
        io.add_mouse_pos_event(float(x), float(y))
        h.frame()
        if imguizmo.im_guizmo.is_over(op):
            return float(x), float(y)
    pytest.fail("no pixel of the gizmo's arrow found")


def test_the_move_gizmo_moves_the_target_along_one_axis_in_one_undo_step(gui, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from imgui_bundle import imgui, imguizmo

    h = GizmoHarness(make(), tmp_path / "probe.json")
    h.frame()
    h.frame()
    h.click("chain.gizmo.move")
    assert h.c.state.gizmo == "move"
    start = h.c.state.target.copy()
    x, y = axis_handle(h, np.array([1.0, 0.0, 0.0]), imguizmo.im_guizmo.OPERATION.translate_x)
    io = imgui.get_io()
    assert h.gizmos.wants_mouse  # the window gives this press to the gizmo, not to the orbit
    assert not any(isinstance(i, it.SetTarget) for i in h.sent)  # hovering moves nothing
    io.add_mouse_button_event(0, True)
    h.frame()
    s = h.c.state
    d = (s.camera.project(s.target * s.scale + [0.01, 0, 0], VP) - s.camera.project(s.target * s.scale, VP))[:2]
    d /= np.linalg.norm(d)
    for k in range(1, 8):
        io.add_mouse_pos_event(x + d[0] * 8 * k, y + d[1] * 8 * k + 5 * k)  # off the axis too: constrained
        h.frame()
    io.add_mouse_button_event(0, False)
    h.frame()
    h.frame()
    moved = h.c.state.target - start
    assert moved[0] > 0.05 and abs(moved[1]) < 1e-9 and abs(moved[2]) < 1e-9
    kinds = [type(i).__name__ for i in h.sent if isinstance(i, it.BeginDrag | it.EndDrag | it.SetTarget)]
    assert kinds[0] == "BeginDrag" and kinds[-1] == "EndDrag" and "SetTarget" in kinds
    assert h.c.state.undo_depth == 1
    h.c.apply(it.Undo())
    np.testing.assert_array_equal(h.c.state.target, start)


def test_dragging_the_view_cube_turns_the_camera(gui, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from imgui_bundle import imgui

    from ik_viewer.viewer.gizmos import VIEW_CUBE_PX

    h = GizmoHarness(make(), tmp_path / "probe.json")
    h.frame()
    h.frame()
    yaw0, pitch0 = h.c.state.camera.yaw, h.c.state.camera.pitch
    cx, cy = VP.x + VP.width - VIEW_CUBE_PX / 2 - 8, VP.y + 8 + VIEW_CUBE_PX / 2
    io = imgui.get_io()
    io.add_mouse_pos_event(cx, cy)
    h.frame()
    assert h.gizmos.wants_mouse  # a press here turns the view, it does not orbit or pick
    io.add_mouse_button_event(0, True)
    h.frame()
    for k in range(1, 8):
        io.add_mouse_pos_event(cx + 3 * k, cy)
        h.frame()
    io.add_mouse_button_event(0, False)
    h.frame()
    assert any(isinstance(i, it.SetViewAngles) for i in h.sent)
    assert h.c.state.camera.yaw != pytest.approx(yaw0, abs=0.05)
    assert h.c.state.camera.pitch == pytest.approx(pitch0, abs=0.05)  # a sideways drag: about the vertical


def ring_handle(h: GizmoHarness) -> tuple[float, float]:
    """A pixel on one of the rotate gizmo's rings (about the effector bone's start)."""
    from imgui_bundle import imgui, imguizmo

    s = h.c.state
    c0 = s.camera.project(s.frames.start_world[s.skeleton.index(s.end_bone)] * s.scale, VP)[:2]
    io = imgui.get_io()
    for angle in np.linspace(0.3, 2 * math.pi + 0.3, 12, endpoint=False):
        d = np.array([math.cos(angle), math.sin(angle)])
        for r in range(10, 200, 2):
            x, y = c0 + d * r
            io.add_mouse_pos_event(float(x), float(y))
            h.frame()
            if imguizmo.im_guizmo.is_over(imguizmo.im_guizmo.OPERATION.rotate):
                return float(x), float(y)
    pytest.fail("no pixel of the rotate gizmo's rings found")


class StillIsNoChange:
    """ImGuizmo as on the machines where the move gizmo's float32 arithmetic leaves no residue:
    ``manipulate`` reports no change in a frame the mouse did not move (the rotate gizmo does
    that everywhere; the translate gizmo here reports a rounding-level move every frame)."""

    def __init__(self, inner) -> None:  # type: ignore[no-untyped-def]
        self._inner = inner

    def __getattr__(self, name: str):  # type: ignore[no-untyped-def]
        return getattr(self._inner, name)

    def manipulate(self, *args):  # type: ignore[no-untyped-def]
        from imgui_bundle import imgui

        changed = self._inner.manipulate(*args)
        d = imgui.get_io().mouse_delta
        return changed and (d.x != 0.0 or d.y != 0.0)


@pytest.mark.parametrize("mode", ["move", "rotate"])
def test_a_gizmo_drag_that_holds_still_is_one_undo_step(gui, tmp_path, monkeypatch, mode) -> None:  # type: ignore[no-untyped-def]
    """Press, move, hold still for 3 frames, move again, release: one drag, one undo step
    (ImGuizmo's is_using() is read inside the gizmo's id; after pop_id() it is always False,
    and a frame without a change ended the drag and the next move began another)."""
    from imgui_bundle import imgui, imguizmo

    from ik_viewer.viewer import gizmos

    monkeypatch.setattr(gizmos, "gizmo", StillIsNoChange(gizmos.gizmo))
    h = GizmoHarness(make(), tmp_path / "probe.json")
    h.frame()
    h.frame()
    h.click(f"chain.gizmo.{mode}")
    assert h.c.state.gizmo == mode
    start_target, start_pose = h.c.state.target.copy(), h.c.state.pose.values.copy()
    if mode == "move":
        x, y = axis_handle(h, np.array([1.0, 0.0, 0.0]), imguizmo.im_guizmo.OPERATION.translate_x)
    else:
        x, y = ring_handle(h)
    h.sent.clear()
    io = imgui.get_io()
    io.add_mouse_button_event(0, True)
    h.frame()
    path = [(x + 6 * k, y + 4 * k) for k in range(1, 5)] + [(x + 24, y + 16)] * 3
    path += [(x + 24 + 6 * k, y + 16 + 4 * k) for k in range(1, 5)]
    for px, py in path:
        io.add_mouse_pos_event(px, py)
        h.frame()
    io.add_mouse_button_event(0, False)
    h.frame()
    h.frame()
    change = it.SetTarget if mode == "move" else it.RotateBone
    kinds = [type(i).__name__ for i in h.sent if isinstance(i, it.BeginDrag | it.EndDrag | change)]
    assert kinds.count("BeginDrag") == 1 and kinds.count("EndDrag") == 1, kinds
    assert kinds[0] == "BeginDrag" and kinds[-1] == "EndDrag" and len(kinds) > 2
    assert h.c.state.undo_depth == 1
    assert not np.array_equal(h.c.state.pose.values, start_pose) or not np.array_equal(h.c.state.target, start_target)
    h.c.apply(it.Undo())
    np.testing.assert_array_equal(h.c.state.target, start_target)
    np.testing.assert_array_equal(h.c.state.pose.values, start_pose)


def cube_faces(h: GizmoHarness) -> dict[str, tuple[float, float]]:
    """Mean screen position of the view cube's red (x), green (y) and blue (z) face vertices,
    read from the frame's background draw list (where the gizmos draw)."""
    from imgui_bundle import imgui

    from ik_viewer.viewer.render.partial import VERTEX, _array

    dl = imgui.get_draw_data().cmd_lists[0]  # the background list comes first
    vtx = _array(dl.vtx_buffer.data_address(), dl.vtx_buffer.size(), VERTEX)
    col = vtx["col"].astype(np.int64)
    r, g, b, a = col & 0xFF, (col >> 8) & 0xFF, (col >> 16) & 0xFF, (col >> 24) & 0xFF
    corner_x = VP.x + VP.width - 140
    in_cube = (vtx["pos"][:, 0] > corner_x) & (vtx["pos"][:, 1] < 140) & (a > 100)
    out = {}
    for name, main, others in (("x", r, (g, b)), ("y", g, (r, b)), ("z", b, (r, g))):
        mask = in_cube & (main > others[0] + 30) & (main > others[1] + 30)
        assert mask.sum() >= 3, name
        out[name] = (float(vtx["pos"][mask, 0].mean()), float(vtx["pos"][mask, 1].mean()))
    return out


@pytest.mark.parametrize("mode", ["none", "move", "rotate"])
def test_the_view_cube_shows_the_faces_the_camera_sees_whatever_the_gizmo(gui, tmp_path, mode: str) -> None:  # type: ignore[no-untyped-def]
    # With no gizmo the cube showed its bottom while the camera looked down; the move gizmo mirrored it.
    h = GizmoHarness(make(), tmp_path / "probe.json")
    h.c.apply(it.SetGizmo(mode))
    h.c.apply(it.SetViewAngles(0.45, 0.3))  # from the front right, above: +x right of +z, +y on top
    h.frame()
    h.frame()
    eye = h.c.state.camera.eye - h.c.state.camera.center
    assert eye[0] > 0 and eye[1] > 0 and eye[2] > 0
    faces = cube_faces(h)
    assert faces["y"][1] < faces["z"][1] - 10  # the top face above the front one
    assert faces["x"][0] > faces["z"][0] + 10  # the +x face right of it


def test_clicked_view_reads_the_direction_from_the_first_step_of_the_turn() -> None:
    from ik_viewer.viewer.gizmos import CUBE_DIRECTIONS, CUBE_STEP, clicked_view

    b0 = np.array([math.sin(0.44) * math.cos(0.21), math.sin(0.21), math.cos(0.44) * math.cos(0.21)])
    for d in CUBE_DIRECTIONS:
        step = (1 - CUBE_STEP) * b0 + CUBE_STEP * d
        b1 = (step / np.linalg.norm(step)).astype(np.float32)  # ImGuizmo works in float32
        yaw, pitch = clicked_view(b0, b1)
        if abs(d[1]) > 0.999:  # from the top or the bottom: a quarter turn of yaw, pitch at the limit
            assert pitch == pytest.approx(math.copysign(math.pi / 2, d[1]))
            assert yaw == pytest.approx(0.0)  # b0's yaw (25 degrees) is nearest to 0
        else:
            eye = np.array([math.cos(pitch) * math.sin(yaw), math.sin(pitch), math.cos(pitch) * math.cos(yaw)])
            np.testing.assert_allclose(eye, d, atol=1e-12)


@pytest.mark.parametrize(("face", "yaw", "pitch"), [("z", 0.0, 0.0), ("x", 90.0, 0.0), ("y", 0.0, 89.0)])
def test_a_click_on_a_view_cube_face_gives_that_faces_view_at_once(gui, tmp_path, face, yaw, pitch) -> None:  # type: ignore[no-untyped-def]
    # The front face gave a raised view with the right face in front: ImGuizmo turns a fifth of the
    # way per frame drawn, and the window stopped drawing after a few frames.
    from imgui_bundle import imgui

    h = GizmoHarness(make(), tmp_path / "probe.json")
    h.frame()
    h.frame()
    x, y = cube_faces(h)[face]  # where the face is drawn
    io = imgui.get_io()
    io.add_mouse_pos_event(x, y)
    h.frame()
    io.add_mouse_button_event(0, True)
    h.frame()
    io.add_mouse_button_event(0, False)
    for _ in range(3):  # what the window draws after a click
        h.frame()
    cam = h.c.state.camera
    assert math.degrees(cam.yaw) == pytest.approx(yaw, abs=1e-9)
    assert math.degrees(cam.pitch) == pytest.approx(pitch, abs=1e-9)
    h.c.apply(it.Orbit(60, -20))  # the user turns the view: the rest of ImGuizmo's turn must not pull it back
    turned = (cam.yaw, cam.pitch)
    io.add_mouse_pos_event(700, 300)
    for _ in range(45):
        h.frame()
    assert (cam.yaw, cam.pitch) == turned
