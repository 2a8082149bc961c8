"""Camera maths without a GL context: matrices, projection, rays, orbit, pan, zoom, framing."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ik_viewer.viewer.camera import OrbitCamera, Viewport, look_at, perspective

VP = Viewport(360, 0, 920, 720)


def test_look_at_is_a_rigid_transform_that_puts_the_centre_on_the_minus_z_axis() -> None:
    eye, centre = np.array([1.0, 2.0, 5.0]), np.array([0.5, 1.0, -1.0])
    V = look_at(eye, centre)
    R = V[:3, :3]
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(R), 1.0)
    assert np.allclose(V @ np.append(eye, 1.0), [0, 0, 0, 1], atol=1e-12)
    c = V @ np.append(centre, 1.0)
    assert np.allclose(c[:2], 0, atol=1e-12) and c[2] < 0
    assert np.isclose(-c[2], np.linalg.norm(centre - eye))


def test_perspective_maps_near_and_far_planes_to_minus_one_and_one() -> None:
    P = perspective(60.0, 1.5, 0.1, 50.0)
    for z, ndc in ((-0.1, -1.0), (-50.0, 1.0)):
        clip = P @ np.array([0.0, 0.0, z, 1.0])
        assert math.isclose(clip[2] / clip[3], ndc, abs_tol=1e-9)
    # The top of the frustum at depth d is d * tan(fov/2).
    d = 3.0
    clip = P @ np.array([0.0, d * math.tan(math.radians(30)), -d, 1.0])
    assert math.isclose(clip[1] / clip[3], 1.0, abs_tol=1e-9)


def test_centre_projects_to_the_middle_of_the_viewport() -> None:
    cam = OrbitCamera(center=np.array([0.2, 1.0, -0.3]), distance=3.0)
    px = cam.project(cam.center, VP)
    assert px[0] == pytest.approx(VP.x + VP.width / 2)
    assert px[1] == pytest.approx(VP.y + VP.height / 2)


def test_up_is_up_on_screen_and_right_is_right() -> None:
    cam = OrbitCamera(center=np.zeros(3), distance=4.0, yaw=0.0, pitch=0.0)
    c, up, right = cam.project(np.array([[0, 0, 0], [0, 0.5, 0], [0.5, 0, 0]]), VP)
    assert up[1] < c[1]  # window y grows downwards
    assert right[0] > c[0]  # yaw 0 looks down -Z, so +X is to the right


def test_points_behind_the_eye_do_not_project() -> None:
    cam = OrbitCamera(center=np.zeros(3), distance=2.0, yaw=0.0, pitch=0.0)
    behind = cam.eye + (cam.eye - cam.center)
    assert np.isnan(cam.project(behind, VP)[0])


@settings(max_examples=60, deadline=None)
@given(
    px=st.floats(VP.x + 1, VP.x + VP.width - 1),
    py=st.floats(1, VP.height - 1),
    depth=st.floats(0.5, 20.0),
    yaw=st.floats(-3.0, 3.0),
    pitch=st.floats(-1.4, 1.4),
)
def test_ray_through_a_pixel_projects_back_to_that_pixel(
    px: float, py: float, depth: float, yaw: float, pitch: float
) -> None:
    cam = OrbitCamera(center=np.array([0.1, 0.9, 0.0]), distance=3.0, yaw=yaw, pitch=pitch)
    origin, d = cam.ray(px, py, VP)
    assert np.isclose(np.linalg.norm(d), 1.0)
    assert np.allclose(origin, cam.eye)
    back = cam.project(origin + depth * d, VP)
    assert back[0] == pytest.approx(px, abs=1e-6)
    assert back[1] == pytest.approx(py, abs=1e-6)


def test_orbit_keeps_the_centre_and_the_distance_and_clamps_pitch() -> None:
    cam = OrbitCamera(center=np.array([1.0, 2.0, 3.0]), distance=5.0)
    yaw0 = cam.yaw
    cam.orbit(100, 0)
    assert cam.yaw != yaw0
    assert np.linalg.norm(cam.eye - cam.center) == pytest.approx(5.0)
    cam.orbit(0, 1e6)
    assert cam.pitch == pytest.approx(math.radians(89.0))
    cam.orbit(0, -1e6)
    assert cam.pitch == pytest.approx(math.radians(-89.0))


def test_pan_moves_the_point_under_the_cursor_with_the_cursor() -> None:
    cam = OrbitCamera(center=np.array([0.0, 1.0, 0.0]), distance=4.0)
    p = cam.center.copy()
    before = cam.project(p, VP)
    cam.pan(40, -25, VP)
    after = cam.project(p, VP)
    # The scene point at the orbit centre's depth follows the mouse exactly.
    assert after[0] - before[0] == pytest.approx(40, abs=1e-6)
    assert after[1] - before[1] == pytest.approx(-25, abs=1e-6)
    assert cam.distance == 4.0


def test_zoom_scales_the_distance_both_ways() -> None:
    cam = OrbitCamera(center=np.zeros(3), distance=4.0)
    cam.zoom(1)
    assert cam.distance == pytest.approx(4.0 * 0.85)
    cam.zoom(-2)
    assert cam.distance == pytest.approx(4.0 / 0.85)


@pytest.mark.parametrize("viewport", [VP, Viewport(0, 0, 400, 900), Viewport(0, 0, 1600, 300)])
def test_frame_puts_every_point_inside_the_viewport(viewport: Viewport) -> None:
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(50, 3)) * [0.3, 0.9, 0.2] + [5.0, 1.0, -2.0]
    cam = OrbitCamera(center=np.zeros(3), distance=100.0)
    cam.frame(pts, viewport)
    px = cam.project(pts, viewport)
    assert np.all(px[:, 0] > viewport.x) and np.all(px[:, 0] < viewport.x + viewport.width)
    assert np.all(px[:, 1] > viewport.y) and np.all(px[:, 1] < viewport.y + viewport.height)
    # ... and uses a good part of it (not framed from miles away).
    span = max(np.ptp(px[:, 0]) / viewport.width, np.ptp(px[:, 1]) / viewport.height)
    assert span > 0.4


def test_reset_returns_to_the_framed_view_from_the_default_direction() -> None:
    cam = OrbitCamera(center=np.zeros(3))
    cam.frame(np.array([[0, 0, 0], [0, 2, 0]]), VP)
    home = (cam.center.copy(), cam.distance, cam.yaw, cam.pitch)
    cam.orbit(300, 120)
    cam.pan(50, 50, VP)
    cam.zoom(3)
    cam.reset()
    assert np.allclose(cam.center, home[0]) and cam.distance == pytest.approx(home[1])
    assert (cam.yaw, cam.pitch) == pytest.approx(home[2:])


def test_pixels_per_unit_matches_the_projection() -> None:
    cam = OrbitCamera(center=np.zeros(3), distance=3.0, yaw=0.0, pitch=0.0)
    a, b = cam.project(np.array([[0, 0, 0], [0, 0.1, 0]]), VP)
    assert (a[1] - b[1]) / 0.1 == pytest.approx(cam.pixels_per_unit(3.0, VP), rel=1e-6)


def test_sees_is_true_only_when_every_point_is_inside_the_viewport_and_in_front() -> None:
    cam = OrbitCamera(center=np.zeros(3), distance=5.0)
    assert cam.sees(np.array([[0.0, 0.0, 0.0], [0.3, -0.2, 0.1]]), VP)
    right = cam.view_matrix()[0, :3]
    edge = 5.0 * math.tan(math.radians(cam.fov_y) / 2) * VP.aspect  # half the view's width at the centre
    assert cam.sees(0.99 * edge * right, VP) and not cam.sees(1.01 * edge * right, VP)
    assert not cam.sees(np.array([[0.0, 0.0, 0.0], cam.eye + 2.0 * (cam.eye - cam.center)]), VP)  # behind the eye
