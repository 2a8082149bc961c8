"""What changed between frames (ik_viewer.viewer.render.damage): GL-free."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from ik_viewer import load_asf
from ik_viewer.resources import default_skeleton_path
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.controller import Controller, build_state
from ik_viewer.viewer.render.damage import Damage, Triangles, merge_boxes, triangle_damage, unique_keys, word_hash
from ik_viewer.viewer.render.scene import build_scene

VP = Viewport(360, 0, 920, 720)


def covers(rects: list[tuple[float, float, float, float]], box: tuple[float, float, float, float]) -> bool:
    return any(r[0] <= box[0] and r[1] <= box[1] and r[2] >= box[2] and r[3] >= box[3] for r in rects)


def test_merged_boxes_cover_every_box_in_few_rectangles() -> None:
    rng = np.random.default_rng(3)
    for n in (1, 5, 40, 400):
        xy = rng.uniform(0, 1200, (n, 2))
        boxes = [(x, y, x + w, y + h) for (x, y), (w, h) in zip(xy, rng.uniform(1, 40, (n, 2)))]
        merged = merge_boxes(boxes)
        assert 1 <= len(merged) <= 4
        assert all(covers(merged, b) for b in boxes)
    # Far-apart boxes stay apart; touching ones merge.
    assert len(merge_boxes([(0, 0, 10, 10), (900, 600, 910, 610)])) == 2
    assert merge_boxes([(0, 0, 10, 10), (10, 0, 20, 10)]) == [(0.0, 0.0, 20.0, 10.0)]
    assert merge_boxes([]) == [] and merge_boxes([(5, 5, 5, 9)]) == []


def triangles(keys: list[int], boxes: list[tuple[float, float, float, float]]) -> Triangles:
    return Triangles(unique_keys(np.array(keys, dtype=np.uint64)), np.array(boxes, dtype=np.float32))


def test_triangle_damage_is_what_appeared_or_went_away_and_order_changes_redraw_all() -> None:
    a, b, c, d = (0, 0, 1, 1), (10, 0, 11, 1), (20, 0, 21, 1), (30, 0, 31, 1)
    prev = triangles([1, 2, 3], [a, b, c])
    assert triangle_damage(prev, prev) == []
    assert triangle_damage(prev, triangles([1, 4, 3], [a, d, c])) == [b, d]  # 2 went, 4 came
    assert triangle_damage(prev, triangles([1, 3, 2], [a, c, b])) is None  # same triangles, new order
    # A repeated triangle is a triangle of its own.
    assert triangle_damage(triangles([1, 1], [a, a]), triangles([1], [a])) == [a]


def test_word_hash_tells_rows_apart() -> None:
    words = np.arange(40, dtype=np.uint32).reshape(8, 5)
    h = word_hash(words)
    assert len(set(h.tolist())) == 8
    assert word_hash(words[3:4])[0] == h[3]


@pytest.fixture(scope="module")
def controller() -> Controller:
    skel = load_asf(default_skeleton_path())
    c = Controller(build_state(skel, str(default_skeleton_path()), viewport=VP), VP)
    c.apply(it.FrameAll(), strict=True)
    return c


def test_scene_damage_is_the_moved_instances(controller: Controller) -> None:
    s = controller.state
    none = triangles([], [])
    damage = Damage()
    scene = build_scene(s)
    assert damage.frame(scene, s.camera, VP, none, (1280, 720)) is None  # nothing to compare with yet
    assert damage.frame(scene, s.camera, VP, none, (1280, 720)) == []  # nothing changed
    # The target moves: its old and new discs are damaged, nothing else.
    moved = scene.spheres.copy()
    moved[-1, 0] += 0.05
    boxes = damage.frame(replace(scene, spheres=moved), s.camera, VP, none, (1280, 720))
    assert boxes is not None and 1 <= len(boxes) <= 2
    for p in (scene.spheres[-1, :3], moved[-1, :3]):
        x, y, _ = s.camera.project(p, VP)
        assert covers(boxes, (x - 2, y - 2, x + 2, y + 2))
    area = sum((b[2] - b[0]) * (b[3] - b[1]) for b in boxes)
    assert area < 0.02 * VP.width * VP.height
    # A resize, or a panel that cannot be compared, redraws everything.
    assert damage.frame(scene, s.camera, VP, none, (1000, 600)) is None
    assert damage.frame(scene, s.camera, VP, None, (1000, 600)) is None


def test_a_new_view_damages_the_whole_scene_but_not_the_panel(controller: Controller) -> None:
    s = controller.state
    damage = Damage()
    scene = build_scene(s)
    panel = triangles([7], [(10, 10, 20, 20)])
    damage.frame(scene, s.camera, VP, panel, (1280, 720))
    camera = replace(s.camera)
    camera.orbit(30, 0)
    boxes = damage.frame(scene, camera, VP, panel, (1280, 720))
    assert boxes == [(VP.x, VP.y, VP.x + VP.width, VP.y + VP.height)]


def test_damaged_rectangles_are_grown_to_whole_pixels() -> None:
    from ik_viewer.viewer.render.partial import whole_pixels

    assert whole_pixels([(9.0, 553.88, 606.89, 591.0)]) == [(9.0, 553.0, 607.0, 591.0)]
    assert whole_pixels([(1.2, 2.0, 3.5, 4.0)], 1.5) == [(0.0, 1.0, 5.0, 5.0)]  # a fractional scale: a pixel more
