"""ImGuizmo over the scene: it reads the state and returns intents, like the panel.

* ``"move"``: a translate gizmo on the target (axis arrows and plane squares
  for constrained moves), beside the free drag of the sphere.
* ``"rotate"``: a rotate gizmo at the effector bone's start, in the bone's
  axis frame ``G_b·C_b``: turning it poses that bone directly (FK), within its
  free DOFs and its limits (:class:`~ik_viewer.viewer.intents.RotateBone`).
* Always: a view cube in the scene's top-right corner (ImGuizmo's view
  manipulator): click a face, an edge or a corner to look from there (at once and
  exactly: :func:`clicked_view`), or drag it to turn the view.

A gizmo drag is one undo step (``BeginDrag`` at the press, ``EndDrag`` at the
release), also when it holds still for a while: ImGuizmo's ``is_using()`` is read
inside each gizmo's id (after ``pop_id()`` it is always False). The window asks
:attr:`Gizmos.wants_mouse` before it gives a press to the scene, so a press on a
gizmo never also orbits the camera.
"""

from __future__ import annotations

import math

import numpy as np
from imgui_bundle import imgui, imguizmo
from numpy.typing import NDArray

from ik_viewer.model.rotations import rotation_log

from . import intents as it
from .camera import Viewport, view_angles
from .state import ViewerState

gizmo = imguizmo.im_guizmo
VIEW_CUBE_PX = 96.0
"""Side of the view cube, unscaled pixels."""


def _m16(M: NDArray[np.float64]) -> imguizmo.im_guizmo.Matrix16:
    """A 4x4 matrix as ImGuizmo takes it: 16 floats, column-major (OpenGL)."""
    return gizmo.Matrix16([float(v) for v in np.asarray(M, dtype=np.float64).T.reshape(16)])


def _mat(m: imguizmo.im_guizmo.Matrix16) -> NDArray[np.float64]:
    return np.asarray(m.values, dtype=np.float64).reshape(4, 4).T


CUBE_DIRECTIONS = tuple(
    np.array((x, y, z), dtype=np.float64) / np.linalg.norm((x, y, z))
    for x in (-1, 0, 1)
    for y in (-1, 0, 1)
    for z in (-1, 0, 1)
    if (x, y, z) != (0, 0, 0)
)
"""The 26 directions a click on the view cube looks from (6 faces, 12 edges, 8 corners), unit, world."""
CUBE_STEP = 0.2
"""ImGuizmo turns the view this share of the way towards the clicked direction each frame (for 40 frames)."""


def clicked_view(back_before: NDArray[np.float64], back_after: NDArray[np.float64]) -> tuple[float, float]:
    """``(yaw, pitch)`` of the face, edge or corner a click on the view cube chose.

    ImGuizmo answers a click by turning the view a fifth of the way towards that direction in
    each of the next 40 frames it draws; the viewer draws only when something changes, so the
    turn stopped part way. Its first step (the camera's backward axis ``back_before`` to
    ``back_after``, world) tells which of the :data:`CUBE_DIRECTIONS` it heads for, and the view
    goes there at once. From the top or the bottom, the yaw is the nearest quarter turn (the
    cube's edges stay square on screen) and the pitch the camera's limit.
    """
    b0 = np.asarray(back_before, dtype=np.float64)
    b1 = np.asarray(back_after, dtype=np.float64)
    b1 = b1 / np.linalg.norm(b1)

    def miss(d: NDArray[np.float64]) -> float:
        step = (1.0 - CUBE_STEP) * b0 + CUBE_STEP * d
        return float(np.linalg.norm(step / max(float(np.linalg.norm(step)), 1e-12) - b1))

    d = min(CUBE_DIRECTIONS, key=miss)
    if abs(d[1]) > 0.999:
        yaw = math.atan2(b0[0], b0[2])
        return round(yaw / (math.pi / 2)) * (math.pi / 2), math.copysign(math.pi / 2, d[1])
    return math.atan2(d[0], d[2]), math.asin(float(d[1]))


def _pose_matrix(R: NDArray[np.float64], t: NDArray[np.float64]) -> NDArray[np.float64]:
    M = np.eye(4)
    M[:3, :3], M[:3, 3] = R, t
    return M


class Gizmos:
    """The scene's gizmos and the press-to-release bookkeeping that makes one drag one step.

    Args:
        scale: The monitor's content scale (sizes the view cube).
    """

    def __init__(self, scale: float = 1.0) -> None:
        self.scale = scale
        self._using = False
        self._hovered = False
        self._cube_pressed = False  # the left button went down on the view cube and is held
        self._cube_dragged = False  # the mouse moved while pressed there: a drag, not a click
        self._cube_clicked = False  # released there without moving: ImGuizmo's turn comes next

    @property
    def wants_mouse(self) -> bool:
        """True while the mouse is over a gizmo or the view cube, or a gizmo is being dragged."""
        return self._using or self._hovered

    def draw(self, state: ViewerState, viewport: Viewport) -> list[it.Intent]:
        """Draw this frame's gizmos in ``viewport`` (window pixels); returns what the user did with them."""
        out: list[it.Intent] = []
        gizmo.begin_frame()
        gizmo.set_drawlist(imgui.get_background_draw_list())
        gizmo.set_rect(viewport.x, viewport.y, viewport.width, viewport.height)
        cam = state.camera
        view = _m16(cam.view_matrix())
        proj = _m16(cam.projection_matrix(viewport.aspect))
        changed = hover = using = False
        goal = state.orientations.get(state.end_bone)
        if state.gizmo == "move":
            frame = np.eye(3) if goal is None else goal
            obj = _m16(_pose_matrix(frame, state.target * state.scale))
            gizmo.push_id("move")
            changed = gizmo.manipulate(view, proj, gizmo.OPERATION.translate, gizmo.MODE.world, obj)
            # Hover asked per operation (the plain is_over() says False here), before the next gizmo's.
            hover = bool(gizmo.is_over(gizmo.OPERATION.translate))
            using = bool(gizmo.is_using())  # inside the gizmo's id: after pop_id() it is always False
            gizmo.pop_id()
            if changed:
                shown = state.target * state.scale
                moved = _mat(obj)[:3, 3]
                # ImGuizmo works in float32: an axis it did not move keeps its float64 value exactly.
                kept = moved.astype(np.float32) == shown.astype(np.float32)
                p = np.where(kept, state.target, moved / state.scale)
                out.append(it.SetTarget((float(p[0]), float(p[1]), float(p[2]))))
            if goal is not None:  # the goal's rings on the target (the binding cannot combine operations)
                ring = _m16(_pose_matrix(goal, state.target * state.scale))
                gizmo.push_id("goal")
                turned = gizmo.manipulate(view, proj, gizmo.OPERATION.rotate, gizmo.MODE.local, ring)
                hover = hover or bool(gizmo.is_over(gizmo.OPERATION.rotate))
                using = using or bool(gizmo.is_using())
                gizmo.pop_id()
                if turned:
                    U, _, Vt = np.linalg.svd(_mat(ring)[:3, :3])  # the nearest rotation to float32's
                    out.append(it.SetOrientation(state.end_bone, tuple(float(v) for v in (U @ Vt).reshape(9))))
                changed = changed or turned
        elif state.gizmo == "rotate":
            b = state.skeleton.bone(state.end_bone)
            frame_world = state.frames.G_world_bone[b.index] @ b.C_world_axis  # the bone's axis frame, world
            start = state.frames.start_world[b.index] * state.scale
            obj = _m16(_pose_matrix(frame_world, start))
            gizmo.push_id("rotate")
            changed = gizmo.manipulate(view, proj, gizmo.OPERATION.rotate, gizmo.MODE.local, obj)
            hover = bool(gizmo.is_over(gizmo.OPERATION.rotate))
            using = bool(gizmo.is_using())
            gizmo.pop_id()
            if changed:
                R_new = _mat(obj)[:3, :3]
                w = rotation_log(R_new @ frame_world.T)
                out.append(it.RotateBone(b.name, (float(w[0]), float(w[1]), float(w[2]))))
        # A move can come a frame before is_using() says so; a drag that holds still changes
        # nothing for a frame, and is_using() (read inside each gizmo's id) keeps it one drag.
        using = changed or using
        if using and not self._using:
            out.insert(0, it.BeginDrag())
        elif self._using and not using:
            out.append(it.EndDrag())
        self._using = using
        out += self._view_cube(view, None if state.gizmo in ("move", "rotate") else proj, cam.distance, viewport)
        self._hovered = hover or bool(gizmo.is_view_manipulate_hovered() or gizmo.is_using_view_manipulate())
        return out

    def _view_cube(
        self,
        view: imguizmo.im_guizmo.Matrix16,
        proj: imguizmo.im_guizmo.Matrix16 | None,
        distance: float,
        viewport: Viewport,
    ) -> list[it.Intent]:
        """The view cube, drawn from this frame's camera.

        ImGuizmo's plain ``ViewManipulate`` reads the camera that this frame's ``Manipulate`` call
        left behind: with no gizmo there was none, and the cube showed its bottom while the camera
        looked down. Then ``proj`` is given, and the overload that sets the camera first is used
        (after a ``Manipulate`` it would replace that gizmo's hover state with its own).
        """
        size = VIEW_CUBE_PX * self.scale
        before = _mat(view)
        pos = imgui.ImVec2(viewport.x + viewport.width - size - 8 * self.scale, viewport.y + 8 * self.scale)
        if proj is None:
            gizmo.view_manipulate(view, distance, pos, imgui.ImVec2(size, size), 0x30FFFFFF)
        else:
            identity = _m16(np.eye(4))
            gizmo.view_manipulate(
                view, proj, gizmo.OPERATION.translate, gizmo.MODE.world, identity, distance, pos,
                imgui.ImVec2(size, size), 0x30FFFFFF,
            )  # fmt: skip
        after = _mat(view)
        io = imgui.get_io()
        left = imgui.MouseButton_.left
        inside = pos.x <= io.mouse_pos.x < pos.x + size and pos.y <= io.mouse_pos.y < pos.y + size
        if imgui.is_mouse_clicked(left):
            self._cube_pressed, self._cube_dragged, self._cube_clicked = inside, False, False
        if self._cube_pressed and imgui.is_mouse_down(left) and (io.mouse_delta.x or io.mouse_delta.y):
            self._cube_dragged = True
        dragging = self._cube_pressed and imgui.is_mouse_down(left)
        if self._cube_pressed and imgui.is_mouse_released(left):
            # ImGuizmo starts its turn in the next frame or so, when it sees the release.
            self._cube_pressed, self._cube_clicked = False, not self._cube_dragged
        if np.allclose(after[:3, :3], before[:3, :3], atol=1e-7):
            return []
        if self._cube_clicked:  # the first step of ImGuizmo's turn: go the whole way now
            self._cube_clicked = False
            yaw, pitch = clicked_view(before[2, :3], after[2, :3])
            return [it.SetViewAngles(yaw, pitch)]
        if not dragging:  # the rest of a turn ImGuizmo still animates: the view is already there
            return []
        yaw, pitch = view_angles(after)
        return [it.SetViewAngles(yaw, pitch)]
