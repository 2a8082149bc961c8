"""Picking and drag-plane maths without a GL context."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from ik_viewer.viewer.camera import OrbitCamera, Viewport
from ik_viewer.viewer.picking import DragPlane, pick_segment, ray_plane, ray_segments_distance, ray_sphere

VP = Viewport(360, 0, 920, 720)
vec3 = arrays(np.float64, 3, elements=st.floats(-5, 5))


def test_ray_sphere_hit_miss_behind_and_inside() -> None:
    o, d = np.zeros(3), np.array([0.0, 0.0, -1.0])
    assert ray_sphere(o, d, [0, 0, -5], 1.0) == pytest.approx(4.0)
    assert ray_sphere(o, d, [0, 1.01, -5], 1.0) is None
    assert ray_sphere(o, d, [0, 0, 5], 1.0) is None  # behind the origin
    assert ray_sphere(o, d, [0, 0, -0.5], 1.0) == 0.0  # starts inside


def _brute_force(o, d, a, b, n=2001):  # type: ignore[no-untyped-def]
    s = np.linspace(0, 1, n)[:, None]
    pts = a + s * (b - a)
    t = np.maximum((pts - o) @ d, 0.0)
    return float(np.min(np.linalg.norm(o + t[:, None] * d - pts, axis=1)))


@settings(max_examples=80, deadline=None)
@given(o=vec3, d=vec3, a=vec3, b=vec3)
def test_ray_segment_distance_matches_brute_force(o, d, a, b) -> None:  # type: ignore[no-untyped-def]
    if np.linalg.norm(d) < 1e-3:
        return
    d = d / np.linalg.norm(d)
    dist, t = ray_segments_distance(o, d, a[None], b[None])
    ref = _brute_force(o, d, a, b)
    assert dist[0] <= ref + 1e-6  # never worse than the sampled optimum ...
    assert dist[0] >= ref - 0.02 * np.linalg.norm(b - a) - 1e-6  # ... and that is 1/2000 of the segment
    assert t[0] >= 0.0


def test_pick_segment_takes_the_nearest_capsule_along_the_ray() -> None:
    o, d = np.zeros(3), np.array([0.0, 0.0, -1.0])
    a = np.array([[-1, 0, -5], [-1, 0, -3], [-1, 3, -1]], dtype=float)
    b = np.array([[1, 0, -5], [1, 0, -3], [1, 3, -1]], dtype=float)
    assert pick_segment(o, d, a, b, 0.1) == 1
    assert pick_segment(o, d, a[[0, 2]], b[[0, 2]], 0.1) == 0
    assert pick_segment(o, d, a[2:], b[2:], 0.1) is None


def test_ray_plane() -> None:
    o, d = np.zeros(3), np.array([0.0, 0.0, -1.0])
    assert np.allclose(ray_plane(o, d, [0, 0, -2], [0, 0, 1]), [0, 0, -2])
    assert ray_plane(o, d, [0, 0, 2], [0, 0, 1]) is None  # behind
    assert ray_plane(o, d, [0, 1, 0], [0, 1, 0]) is None  # parallel


@settings(max_examples=40, deadline=None)
@given(
    yaw=st.floats(-3, 3),
    pitch=st.floats(-1.2, 1.2),
    target=arrays(np.float64, 3, elements=st.floats(-0.5, 0.5)),
    grab=st.tuples(st.floats(-6, 6), st.floats(-6, 6)),
    move=st.tuples(st.floats(-200, 200), st.floats(-200, 200)),
)
def test_dragged_target_follows_the_cursor_in_the_view_plane(yaw, pitch, target, grab, move) -> None:  # type: ignore[no-untyped-def]
    cam = OrbitCamera(center=np.array([0.0, 1.0, 0.0]), distance=3.0, yaw=yaw, pitch=pitch)
    p0 = np.array([0.0, 1.0, 0.0]) + target
    px0 = cam.project(p0, VP)
    # Grab a few pixels off the centre of the sphere: the target must not jump.
    gx, gy = px0[0] + grab[0], px0[1] + grab[1]
    plane = DragPlane.start(p0, cam.forward, *cam.ray(gx, gy, VP))
    same = plane.target_for(*cam.ray(gx, gy, VP))
    assert same is not None and np.allclose(same, p0, atol=1e-9)
    p1 = plane.target_for(*cam.ray(gx + move[0], gy + move[1], VP))
    assert p1 is not None
    # It stays in the plane through the target facing the camera ...
    assert float((p1 - p0) @ cam.forward) == pytest.approx(0.0, abs=1e-9)
    # ... and its centre moves on screen exactly as the mouse did.
    px1 = cam.project(p1, VP)
    assert px1[0] - px0[0] == pytest.approx(move[0], abs=1e-6)
    assert px1[1] - px0[1] == pytest.approx(move[1], abs=1e-6)


def test_a_click_on_a_hand_bone_picks_that_bone_not_the_thumb_beside_it() -> None:
    # The hand's, the thumb's and the fingers' capsules overlap: the nearest hit along the ray
    # was often the tiny thumb (or the wrist) while the cursor was on the hand.
    from ik_viewer import load_asf
    from ik_viewer.resources import default_skeleton_path
    from ik_viewer.viewer.controller import build_state
    from ik_viewer.viewer.interaction import Pointer
    from ik_viewer.viewer.render.scene import build_scene

    skel = load_asf(default_skeleton_path())
    s = build_state(skel, "x.asf", None, None, viewport=VP)  # the rest pose: the hand open, the thumb apart
    scene = build_scene(s)
    pointer = Pointer()
    for bone in ("rhand", "lhand", "rwrist", "rfingers", "rthumb"):
        row = int(np.flatnonzero(scene.capsule_bones == skel.index(bone))[0])
        for f in np.linspace(0.15, 0.85, 8):
            on_axis = scene.capsules[row, 0:3] * (1 - f) + scene.capsules[row, 3:6] * f
            px = s.camera.project(on_axis, VP)
            origin, direction = s.camera.ray(px[0], px[1], VP)
            assert pointer._pick_bone(origin, direction, s, scene, VP) == bone, (bone, f)


def test_of_overlapping_capsules_the_one_the_ray_passes_closest_to_wins() -> None:
    o, d = np.zeros(3), np.array([0.0, 0.0, -1.0])
    a = np.array([[0.05, -1.0, -5.0], [-2.0, 0.0, -5.2]])  # nearer, grazed; farther by 0.2, on its axis
    b = np.array([[0.05, 1.0, -5.0], [2.0, 0.0, -5.2]])
    assert pick_segment(o, d, a, b, 0.1) == 1
    a[1, 2] = b[1, 2] = -6.0  # far behind: the nearer one wins
    assert pick_segment(o, d, a, b, 0.1) == 0
