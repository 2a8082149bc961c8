"""End to end: the real ``ik-viewer`` window under Xvfb, driven by xdotool.

The app is started as a user would start it. Two hooks make it observable:
``--dump-state`` (the final state as JSON, written on exit) and
``IK_VIEWER_UI_PROBE`` (the panel's widget rectangles, so the tests click the
real checkbox and the real path field, wherever the layout puts them).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import xscreen
from conftest import SCREEN
from samples import bvh_sample, sample

from ik_viewer import load_amc, load_asf, load_bvh
from ik_viewer.model.fk import bone_frames
from ik_viewer.resources import default_motion_path, default_skeleton_path, skate_motion_path
from ik_viewer.viewer.interaction import TRAIL_S
from ik_viewer.viewer.render.png import write_png
from ik_viewer.viewer.render.scene import BACKGROUND, SOURCE, TARGET

STEP_S = 0.12  # between input events, so the app polls between press and release


class App:
    """One running ``ik-viewer view`` process."""

    def __init__(self, display: str, tmp: Path, *args: str) -> None:
        self.display = display
        self.probe_path = tmp / "probe.json"
        self.dump_path = tmp / "state.json"
        for stale in (self.probe_path, self.dump_path):  # an earlier app's, in the same test
            stale.unlink(missing_ok=True)
        # A config folder of its own: the layout (imgui.ini) and the recent files of one test never reach another.
        self.config = tmp / "config"
        env = {
            **os.environ,
            "DISPLAY": display,
            "IK_VIEWER_UI_PROBE": str(self.probe_path),
            "XDG_CONFIG_HOME": str(self.config),
        }
        env.pop("WAYLAND_DISPLAY", None)
        cmd = [sys.executable, "-m", "ik_viewer", "view", *args, "--no-vsync", "--dump-state", str(self.dump_path)]
        self.log = tmp / "app.log"
        self.proc = subprocess.Popen(cmd, env=env, cwd=tmp, stdout=self.log.open("w"), stderr=subprocess.STDOUT)

    def probe(self) -> dict[str, Any]:
        try:
            return json.loads(self.probe_path.read_text())
        except (OSError, ValueError):
            return {}

    def wait_probe(self, ok: Callable[[dict[str, Any]], bool], what: str, timeout: float = 30.0) -> dict[str, Any]:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                pytest.fail(f"viewer exited ({self.proc.returncode}) while waiting for {what}:\n{self.log.read_text()}")
            data = self.probe()
            if data and ok(data):
                return data
            time.sleep(0.05)
        pytest.fail(f"timed out waiting for {what}; probe: {sorted(self.probe())}\n{self.log.read_text()}")

    def wait_ready(self) -> dict[str, Any]:
        """Until the window has drawn a few frames and has the keyboard focus (it is mapped)."""
        return self.wait_probe(
            lambda d: d.get("app", {}).get("focused") and d["app"].get("frames", 0) >= 3, "the window to be ready"
        )

    def xdo(self, *args: str) -> None:
        subprocess.run(["xdotool", *args], env={**os.environ, "DISPLAY": self.display}, check=True, timeout=10)

    def window_id(self) -> str:
        r = subprocess.run(
            ["xdotool", "search", "--onlyvisible", "--name", " - ik-viewer$"],
            env={**os.environ, "DISPLAY": self.display},
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
        return r.stdout.split()[0]

    def resize(self, width: int, height: int) -> dict[str, Any]:
        """Resize the window as a user would; returns the probe once the app has drawn that size."""
        self.xdo("windowsize", self.window_id(), str(width), str(height))
        return self.wait_probe(lambda d: d.get("app", {}).get("size") == [width, height], f"a {width}x{height} frame")

    def screen(self) -> np.ndarray:
        """What the display shows now, ``(h, w, 3)`` int RGB."""
        return xscreen.grab(self.display, 0, 0, *SCREEN).astype(int)

    def wait_screen(self, ok: Callable[[np.ndarray], bool], what: str, timeout: float = 15.0) -> np.ndarray:
        """The screen once ``ok(screen)`` holds; fails (saving the last screen next to the log) on timeout."""
        deadline = time.monotonic() + timeout
        while True:
            shot = self.screen()
            if ok(shot):
                return shot
            if time.monotonic() > deadline:
                write_png(self.log.with_name("screen.png"), shot.astype(np.uint8))
                pytest.fail(f"timed out waiting for {what} on screen (see {self.log.with_name('screen.png')})")
            time.sleep(0.2)

    def centre(self, name: str) -> tuple[int, int]:
        x0, y0, x1, y1 = self.probe()[name]["rect"]
        return int((x0 + x1) / 2), int((y0 + y1) / 2)

    def click(self, x: float, y: float) -> None:
        self.xdo("mousemove", str(int(x)), str(int(y)))
        time.sleep(STEP_S)
        self.xdo("mousedown", "1")
        time.sleep(STEP_S)
        self.xdo("mouseup", "1")
        time.sleep(STEP_S)

    def drag(self, start: tuple[float, float], end: tuple[float, float], steps: int = 8) -> None:
        self.xdo("mousemove", str(round(start[0])), str(round(start[1])))
        time.sleep(STEP_S)
        self.xdo("mousedown", "1")
        time.sleep(STEP_S)
        for k in range(1, steps + 1):
            x = start[0] + (end[0] - start[0]) * k / steps
            y = start[1] + (end[1] - start[1]) * k / steps
            self.xdo("mousemove", str(round(x)), str(round(y)))
            time.sleep(STEP_S / 2)
        time.sleep(STEP_S)
        self.xdo("mouseup", "1")
        time.sleep(STEP_S)

    def quit(self) -> dict[str, Any]:
        self.xdo("key", "ctrl+q")
        try:
            code = self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            pytest.fail("viewer did not quit on Ctrl+Q")
        assert code == 0, self.log.read_text()
        assert "Traceback" not in self.log.read_text()
        return json.loads(self.dump_path.read_text())

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10)


@pytest.fixture
def app(xserver: str, tmp_path: Path):  # type: ignore[no-untyped-def]
    apps: list[App] = []

    def start(*args: str) -> App:
        a = App(xserver, tmp_path, *args)
        apps.append(a)
        return a

    yield start
    for a in apps:
        a.stop()


@pytest.fixture(scope="module")
def frame0():  # type: ignore[no-untyped-def]
    """The bundled skeleton and the first pose of the bundled walk (what a plain ``ik-viewer`` shows)."""
    skel = load_asf(default_skeleton_path())
    pose = load_amc(default_motion_path(), skel)[0]
    return skel, pose


def test_dragging_the_target_makes_the_effector_follow(app, frame0) -> None:  # type: ignore[no-untyped-def]
    skel, pose = frame0
    a = app()  # no files: the bundled skeleton and motion
    x, y = a.wait_ready()["scene.target"]["px"]
    a.drag((x, y), (x + 90, y - 70))
    time.sleep(0.3)
    got = a.quit()
    assert got["skeleton"] == str(default_skeleton_path())
    assert got["end_bone"] == "rfingers" and got["start_bone"] == "lowerback"
    # The target followed the mouse in the view plane ...
    assert got["target_screen"] == pytest.approx([x + 90, y - 70], abs=1.5)
    # ... and the effector followed the target, away from where it started.
    start = bone_frames(skel, pose.values).end_world[skel.index("rfingers")]
    effector, target = np.array(got["effector"]), np.array(got["target"])
    assert np.linalg.norm(effector - start) > 2.0
    assert np.linalg.norm(effector - target) < 1e-2
    assert got["converged"] is True
    assert got["frame_ms_median"] > 0


def test_two_drags_then_ctrl_z_twice_give_back_the_start_pose_exactly(app, frame0) -> None:  # type: ignore[no-untyped-def]
    skel, pose = frame0
    a = app()
    x, y = a.wait_ready()["scene.target"]["px"]
    a.drag((x, y), (x + 60, y - 50))
    a.wait_probe(lambda d: d.get("history.undo", {}).get("text") == "1", "one undo step after a drag", 10)
    x2, y2 = a.probe()["scene.target"]["px"]
    a.drag((x2, y2), (x2 - 30, y2 - 60))
    a.wait_probe(lambda d: d.get("history.undo", {}).get("text") == "2", "two undo steps", 10)
    for _ in range(2):
        a.xdo("key", "ctrl+z")
        time.sleep(STEP_S)
    a.wait_probe(lambda d: d.get("history.undo", {}).get("text") == "0", "the steps undone", 10)
    got = a.quit()
    assert got["undo_depth"] == 0
    assert got["pose"] == skel.pose_to_dict(pose)  # exactly: the same floats
    assert got["target_screen"] == pytest.approx([x, y], abs=0.5)


def test_key_a_pose_then_save_the_edits_and_the_motion(app, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    asf, amc = tmp_path / "humanoid.asf", tmp_path / "skate.amc"
    shutil.copy(default_skeleton_path(), asf)
    shutil.copy(skate_motion_path(), amc)
    a = app(str(asf), str(amc))
    x, y = a.wait_ready()["scene.target"]["px"]
    a.drag((x, y), (x + 50, y - 40))
    for section, inside in (("chain", "chain.effector"), ("locks", "locks.root"), ("solver", "solver.status")):
        a.click(*a.centre(f"{section}.header"))  # folded: the Motion section comes into view
        a.wait_probe(lambda d, k=inside: k not in d, f"the {section} section folded", 10)
    a.wait_probe(lambda d: d.get("motion.key", {}).get("visible"), "the Key pose button", 10)
    a.click(*a.centre("motion.key"))
    a.wait_probe(lambda d: "motion.edit.0" in d, "the key in the list of edits", 30)
    a.xdo("key", "ctrl+s")
    saved = amc.with_name("skate.edits.json")
    deadline = time.monotonic() + 10
    while not saved.exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert saved.exists(), "Ctrl+S did not save the edits"
    a.click(*a.centre("output.header"))
    a.wait_probe(lambda d: d.get("output.save_motion", {}).get("visible"), "the Save motion button", 10)
    a.click(*a.centre("output.save_motion"))
    out = tmp_path / "skate_edited.amc"  # the field's default: the motion's own name, in its folder
    deadline = time.monotonic() + 10
    while not out.exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    got = a.quit()
    assert [o["op"] for o in json.loads(saved.read_text())["ops"]] == ["key_pose"]
    skel = load_asf(asf)
    original, edited = load_amc(amc, skel), load_amc(out, skel)
    assert len(edited) == len(original)
    np.testing.assert_array_equal(edited.frame_numbers, original.frame_numbers)
    end = bone_frames(skel, edited.values[0]).end_world[skel.index(got["end_bone"])]
    assert np.linalg.norm(end - np.array(got["target"])) < 1e-2  # the keyed frame meets the dragged target
    far = len(original) // 2  # outside the key's window: untouched
    np.testing.assert_allclose(edited.values[far], original.values[far], rtol=0, atol=1e-9)


def test_the_move_gizmo_drags_the_target_along_x_in_the_window(app, frame0) -> None:  # type: ignore[no-untyped-def]
    skel, pose = frame0
    start = bone_frames(skel, pose.values).end_world[skel.index("rfingers")]  # the target starts on the effector
    a = app()
    a.wait_ready()
    a.click(*a.centre("chain.gizmo.move"))
    probe = a.wait_probe(lambda d: d.get("chain.gizmo.move", {}).get("text") == "on", "the move gizmo", 10)
    x, y = probe["scene.target"]["px"]
    dx, dy = probe["gizmo"]["x_axis_px"]
    ux, uy = dx / math.hypot(dx, dy), dy / math.hypot(dx, dy)
    grab = None
    for r in range(14, 160, 4):  # along world x on screen until ImGuizmo's arrow is under the mouse
        a.xdo("mousemove", str(round(x + ux * r)), str(round(y + uy * r)))
        time.sleep(STEP_S)
        if a.probe().get("gizmo", {}).get("hover"):
            grab = (x + ux * r, y + uy * r)
            break
    assert grab is not None, "the gizmo's x arrow was not found"
    a.drag(grab, (grab[0] + ux * 60, grab[1] + uy * 60 + 25))  # off the axis too: only x may move
    got = a.quit()
    moved = np.array(got["target"]) - start
    assert abs(moved[0]) > 0.1 and abs(moved[1]) < 1e-6 and abs(moved[2]) < 1e-6
    assert got["undo_depth"] == 1  # the gizmo drag is one step


def rgb8(c: tuple[float, ...]) -> np.ndarray:
    return np.round(np.asarray(c[:3]) * 255).astype(int)


def target_pixels(shot: np.ndarray, x: float, y: float, half: int = 20) -> tuple[np.ndarray, int]:
    """Centroid (window pixels) and count of the target-green pixels within ``half`` of ``(x, y)``.

    The lit sphere is TARGET times a factor in [ambient, 1] (darker towards its
    rim); its centroid is compared, not one pixel.
    """
    x0, y0 = int(x) - half, int(y) - half
    patch = shot[max(y0, 0) : int(y) + half + 1, max(x0, 0) : int(x) + half + 1].astype(float)
    t = rgb8(TARGET).astype(float)
    k = (patch @ t) / (t @ t)  # the shading factor of the best-fitting shade of the target colour
    green = (k > 0.5) & (np.linalg.norm(patch - k[..., None] * t, axis=2) < 12)
    rows, cols = np.nonzero(green)
    if not rows.size:
        return np.array([np.nan, np.nan]), 0
    return np.array([cols.mean() + max(x0, 0) + 0.5, rows.mean() + max(y0, 0) + 0.5]), int(rows.size)


def test_after_a_resize_the_scene_fills_the_window_and_the_drawn_target_is_grabbed(app) -> None:  # type: ignore[no-untyped-def]
    # The scene was placed with the framebuffer height read at start-up: a band of
    # the old height difference (230 px at 1500x950) stayed black, everything was
    # drawn shifted by it, and a press on the visible target orbited instead.
    # A target out of the arm's reach, between the body and the camera: no bone hides it.
    a = app("--target", "6", "13", "26")
    a.wait_ready()
    for width, height in [(1500, 950), (800, 500)]:
        a.resize(width, height)

        def drawn_right(shot: np.ndarray, w: int = width, h: int = height) -> bool:
            # The target is drawn where the camera maths puts it (the bug moved it by
            # the change in height, 230 px at 1500x950) ... as the latest frame says: at a new
            # width the strip may take a frame to lay itself out again (two lines at 800 px).
            x, y = a.probe()["scene.target"]["px"]
            centroid, count = target_pixels(shot, x, y)
            if count < 12 or not np.linalg.norm(centroid - (x, y)) < 1.5:
                return False
            # ... and the scene reaches every edge of its part of the window (right of the panel,
            # above the strip and the status bar): no band.
            _, sy, _, sh = a.probe()["scene.viewport"]["xywh"]
            edges = [shot[py, w - 3] for py in (int(sy) + 2, int(sy + sh / 2), int(sy + sh) - 3)]
            return all(np.abs(c - rgb8(BACKGROUND)).max() <= 2 for c in edges)

        # The probe is written before the frame is presented: wait for the screen (a few frames on a slow machine).
        a.wait_screen(drawn_right, f"the scene at {width}x{height}")
        x, y = a.probe()["scene.target"]["px"]
        # A drag from the drawn target moves it (an orbit would leave it elsewhere).
        end = (x + 60, y - 45)
        a.drag((x, y), end)
        moved = a.wait_probe(lambda d, e=end: d["scene.target"]["px"] == pytest.approx(list(e), abs=1.5), "the drag")
        assert moved["app"]["size"] == [width, height]
    got = a.quit()
    assert got["target_screen"] == pytest.approx(list(end), abs=1.5)


def test_an_idle_window_draws_no_frame(app) -> None:  # type: ignore[no-untyped-def]
    # The loop polled and redrew flat out: about 175 % of a 2-core machine while nothing happened.
    # Counted in frames, not CPU time: an idle window draws none (the probe counts every frame drawn).
    a = app()
    x, y = a.wait_ready()["scene.target"]["px"]
    drawn = a.probe()["app"]["frames"]
    for _ in range(100):  # start-up settles: the frames owed after the last event (focus, expose) are drawn
        time.sleep(0.5)
        now = a.probe()["app"]["frames"]
        if now == drawn:
            break
        drawn = now
    else:
        pytest.fail(f"the window never stopped drawing ({drawn} frames)")
    time.sleep(3.0)
    assert a.proc.poll() is None
    assert a.probe()["app"]["frames"] == drawn, "an idle window drew frames"
    # Waiting, not frozen: it answers at once.
    a.drag((x, y), (x - 50, y + 40), steps=4)
    got = a.quit()
    assert got["target_screen"] == pytest.approx([x - 50, y + 40], abs=1.5)
    assert got["frame_ms_median"] > 0


def test_during_playback_a_drag_from_the_target_grabs_it_and_pauses(app) -> None:  # type: ignore[no-untyped-def]
    # It orbited: the target rides on the hand and had moved on by the time the press arrived.
    a = app()
    a.wait_ready()
    a.xdo("key", "space")
    a.wait_probe(lambda d: d.get("motion.play", {}).get("text") == "Pause", "playback to start")
    time.sleep(0.5)
    for _ in range(5):  # a try that misses counts only if the press came within the trail's window of the look
        looked = time.monotonic()
        x, y = a.probe()["scene.target"]["px"]  # where it was drawn a moment ago
        a.xdo("mousemove", str(round(x)), str(round(y)))
        a.xdo("mousedown", "1")
        late = time.monotonic() - looked > TRAIL_S  # a loaded machine: slower than the user the trail allows for
        time.sleep(STEP_S)
        for k in range(1, 9):
            a.xdo("mousemove", str(round(x + 60 * k / 8)), str(round(y - 45 * k / 8)))
            time.sleep(STEP_S / 2)
        time.sleep(STEP_S)
        a.xdo("mouseup", "1")
        time.sleep(STEP_S)
        if a.probe().get("motion.play", {}).get("text") == "Play" or not late:
            break
    paused = a.wait_probe(lambda d: d["motion.play"].get("text") == "Play", "playback to pause")
    time.sleep(0.5)
    assert a.probe()["scene.target"] == paused["scene.target"]  # paused: it stays
    got = a.quit()
    # The drag posed the paused frame: the hand is on the target, which moved with the cursor
    # from wherever the hand was at the press (it keeps moving between the probe and the press).
    assert np.linalg.norm(np.array(got["effector"]) - np.array(got["target"])) < 1e-2
    assert got["target_screen"] == pytest.approx(paused["scene.target"]["px"], abs=1.5)


def test_f1_and_question_mark_toggle_the_help_and_escape_hides_it(app) -> None:  # type: ignore[no-untyped-def]
    from ik_viewer.viewer.interaction import CONTROLS

    a = app("--verbose")  # prints the median frame time on exit
    a.wait_ready()
    for key, shown in [("F1", True), ("question", False), ("question", True), ("Escape", False)]:
        a.xdo("key", key)
        data = a.wait_probe(lambda d, s=shown: ("help" in d) == s, f"{key} to {'show' if shown else 'hide'} the help")
        if shown:
            assert len(data["help"]["rows"]) == len(CONTROLS)
    a.quit()
    assert "median frame time" in a.log.read_text()


def test_a_dof_locked_in_the_panel_does_not_move_when_dragging(app, frame0) -> None:  # type: ignore[no-untyped-def]
    skel, pose = frame0
    a = app()
    a.wait_ready()
    a.click(*a.centre("files.header"))  # folded: the DOF tree comes into view
    a.wait_probe(lambda d: d.get("locks.rhumerus.rx", {}).get("visible"), "the rhumerus rx checkbox")
    # The boxes stand out from the panel (they were dark blue on dark grey).
    x0, y0, x1, y1 = a.probe()["locks.rhumerus.rx"]["rect"]
    side = y1 - y0  # the box is square, at the left of the item; its label follows
    shot = a.screen()
    box = shot[int(y0) + 2 : int(y1) - 2, int(x0) + 2 : int(x0 + side) - 2].reshape(-1, 3)
    beside = shot[int(y0) : int(y1), int(x0) - 6 : int(x0) - 2].reshape(-1, 3)  # the table cell around it
    luma = np.array([0.2126, 0.7152, 0.0722])
    assert float(np.median(box @ luma) - np.median(beside @ luma)) > 40
    a.click(*a.centre("locks.rhumerus.rx"))
    a.wait_probe(lambda d: d["locks.rhumerus.rx"].get("text") == "on", "the checkbox to be ticked", 10)
    x, y = a.probe()["scene.target"]["px"]
    a.drag((x, y), (x + 80, y - 90))
    time.sleep(0.3)
    got = a.quit()
    assert got["locked"] == {"rhumerus": ["rx"]}
    before = skel.pose_to_dict(pose)
    assert got["pose"]["rhumerus"]["rx"] == pytest.approx(before["rhumerus"]["rx"], abs=1e-9)
    # The drag did move the chain: the free DOFs changed.
    changed = [
        (b, d)
        for b in ("rhumerus", "rradius", "rclavicle", "thorax", "upperback", "lowerback")
        for d in before[b]
        if not math.isclose(got["pose"][b][d], before[b][d], abs_tol=1e-6)
    ]
    assert len(changed) >= 2 and ("rhumerus", "rx") not in changed
    start = bone_frames(skel, pose.values).end_world[skel.index("rfingers")]
    assert np.linalg.norm(np.array(got["effector"]) - start) > 1.0


def test_a_bad_file_from_the_path_field_shows_its_error_and_the_app_keeps_running(app, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    bad = tmp_path / "bad.asf"
    bad.write_text(":version 1.10\n:name broken\n:root\n  order TX TY TZ\n  this is not ASF\n")
    a = app()
    a.wait_ready()
    a.wait_probe(lambda d: d.get("files.path", {}).get("visible"), "the path field (Files starts open)", 10)
    a.click(*a.centre("files.path"))
    a.xdo("type", "--delay", "10", str(bad))
    time.sleep(STEP_S)
    a.click(*a.centre("files.load"))
    err = a.wait_probe(lambda d: "error" in d, "the error message", 10)["error"]
    assert err["visible"]
    assert str(bad) in err["text"] and ":" in err["text"].replace(str(bad), "", 1)
    assert a.proc.poll() is None  # still running
    # Still interactive: the scene answers a drag after the error.
    x, y = a.probe()["scene.target"]["px"]
    a.drag((x, y), (x + 40, y + 30), steps=4)
    got = a.quit()
    assert got["skeleton"] == str(default_skeleton_path())  # the old skeleton stayed
    assert got["target_screen"] == pytest.approx([x + 40, y + 30], abs=1.5)


@pytest.mark.e2e
@pytest.mark.slow
def test_without_a_display_the_viewer_says_so_in_one_line(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = subprocess.run(
        [sys.executable, "-m", "ik_viewer"], env=env, capture_output=True, text=True, timeout=60, cwd=tmp_path
    )
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: cannot open a window") and "ik-viewer render" in lines[0]


@pytest.mark.e2e
@pytest.mark.slow
def test_bad_view_options_fail_before_a_window_opens(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    for args, message in [
        (["--end", "nope"], "unknown bone 'nope'"),
        (["--lock", "rhumerus:tx"], "has no dof 'tx'"),
        (["--end", "lhand", "--start", "rclavicle"], "valid start bones"),
    ]:
        r = subprocess.run(
            [sys.executable, "-m", "ik_viewer", "view", *args], env=env, capture_output=True, text=True, timeout=60
        )
        assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr


def title(a: App) -> str:
    r = subprocess.run(
        ["xdotool", "getwindowname", a.window_id()],
        env={**os.environ, "DISPLAY": a.display},
        capture_output=True,
        text=True,
        timeout=10,
        check=True,
    )
    return r.stdout.strip()


def test_after_a_key_the_title_marks_unsaved_edits_and_ctrl_q_asks_first(app, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    # Loading another file or Ctrl+Q after a key pose asked nothing, and nothing marked the edits.
    asf, amc = tmp_path / "humanoid.asf", tmp_path / "skate.amc"
    shutil.copy(default_skeleton_path(), asf)
    shutil.copy(skate_motion_path(), amc)
    a = app(str(asf), str(amc))
    a.wait_ready()
    assert title(a) == "skate.amc (humanoid.asf) - ik-viewer"  # the files' names, not the ASF's :name
    for section in ("files", "chain", "locks", "solver"):
        a.click(*a.centre(f"{section}.header"))
        time.sleep(STEP_S)
    a.wait_probe(lambda d: d.get("motion.key", {}).get("visible"), "the Key pose button", 10)
    a.click(*a.centre("motion.key"))
    a.wait_probe(lambda d: "status.unsaved" in d, "the unsaved mark in the status bar", 30)
    deadline = time.monotonic() + 10
    while not title(a).startswith("* ") and time.monotonic() < deadline:
        time.sleep(0.1)
    assert title(a) == "* skate.amc (humanoid.asf) - ik-viewer"
    a.xdo("key", "ctrl+q")
    a.wait_probe(lambda d: d.get("unsaved.cancel", {}).get("visible"), "the save-discard-cancel prompt", 10)
    a.click(*a.centre("unsaved.cancel"))
    a.wait_probe(lambda d: "unsaved.cancel" not in d, "the prompt gone", 10)
    assert a.proc.poll() is None  # Cancel: still open
    a.xdo("key", "ctrl+q")
    a.wait_probe(lambda d: d.get("unsaved.save", {}).get("visible"), "the prompt again", 10)
    a.click(*a.centre("unsaved.save"))  # save, then quit
    code = a.proc.wait(timeout=20)
    assert code == 0 and "Traceback" not in a.log.read_text()
    assert "median frame time" not in a.log.read_text()  # frame timings only under --verbose
    saved = json.loads(amc.with_name("skate.edits.json").read_text())
    assert [o["op"] for o in saved["ops"]] == ["key_pose"]


def test_the_layout_is_remembered_between_runs(app, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    a = app()
    first = a.wait_ready()
    width = first["panel"]["width"]
    a.click(*a.centre("chain.header"))  # fold Chain
    a.wait_probe(lambda d: "chain.effector" not in d, "the Chain section folded", 10)
    y = first["app"]["size"][1] // 3
    a.drag((width - 2, y), (width + 118, y), steps=6)  # the panel's right edge
    a.wait_probe(lambda d: d["panel"]["width"] > width + 60, "a wider panel", 10)
    a.resize(1100, 650)
    wider = a.probe()["panel"]["width"]
    a.quit()
    ini = (a.config / "ik-viewer" / "imgui.ini").read_text()
    assert "[Window][ik-viewer]" in ini and "[ik-viewer][Window]\nSize=1100,650" in ini
    b = app()
    again = b.wait_ready()
    assert again["app"]["size"] == [1100, 650]
    assert again["panel"]["width"] == pytest.approx(wider, abs=1)
    assert "chain.header" in again and "chain.effector" not in again  # still folded
    assert "files.open" in again  # and Files still open
    b.quit()


def test_the_status_bar_shows_a_message_after_the_panel_is_scrolled_and_the_wheel_scrolls_three_lines(app) -> None:  # type: ignore[no-untyped-def]
    # Ctrl+S, Save motion and Key pose showed nothing while the panel was scrolled down.
    a = app()
    start = a.wait_ready()
    y0 = start["chain.header"]["rect"][1]
    line = start["files.path"]["rect"][3] - start["files.path"]["rect"][1]  # a frame: the font plus padding
    a.xdo("mousemove", "150", "400")
    time.sleep(STEP_S)
    a.xdo("click", "5")  # one notch of the wheel, down
    moved = a.wait_probe(lambda d: d["chain.header"]["rect"][1] < y0, "the panel to scroll")
    step = y0 - moved["chain.header"]["rect"][1]
    assert 2.0 * (line - 6) <= step <= 3.5 * (line - 6), (step, line)  # about three lines of text
    for _ in range(40):
        a.xdo("click", "5")
    time.sleep(0.5)
    assert not a.probe()["files.header"]["visible"]  # scrolled down, far
    a.xdo("key", "ctrl+s")  # the bundled walk is the package's: no file to save edits beside (an error)
    got = a.wait_probe(lambda d: "error" in d, "the error in the status bar", 10)
    h = got["app"]["size"][1]
    assert got["error"]["visible"] and "no motion file" in got["error"]["text"]
    x0, y_top, x1, y_bottom = got["status.bar"]["rect"]
    assert y_bottom == pytest.approx(h) and x0 == 0 and y_top > h - 80
    ex0, ey0, ex1, ey1 = got["error"]["rect"]
    assert y_top <= ey0 and ey1 <= y_bottom  # inside the bar, at the bottom of the window
    a.quit()


@pytest.mark.xfail(
    strict=False,
    reason="flaky in fresh-clone CI runs (3 of 5): the folder typed into the browser's path field is sometimes "
    "not taken and the listing stays in the source's folder; cause not found yet (reported on issue #27)",
)
def test_retarget_from_the_browser_draws_both_and_saves_the_result(app, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    target = bvh_sample("bvh_example.bvh")
    asf, amc = tmp_path / "07-walk.asf", tmp_path / "07_05-walk.amc"  # outputs go beside the source motion
    shutil.copy(sample("cmu_07/07-walk.asf"), asf)
    shutil.copy(sample("cmu_07/07_05-walk.amc"), amc)
    a = app(str(asf), str(amc))
    a.wait_ready()
    folds = (
        ("chain", "chain.effector"),
        ("locks", "locks.root"),
        ("solver", "solver.status"),
        ("motion", "motion.key"),
    )
    for section, inside in folds:
        a.click(*a.centre(f"{section}.header"))
        a.wait_probe(lambda d, k=inside: k not in d, f"the {section} section folded", 10)
    a.click(*a.centre("retarget.header"))
    a.wait_probe(lambda d: d.get("retarget.open", {}).get("visible"), "the Retarget... button", 10)
    a.click(*a.centre("retarget.open"))
    a.wait_probe(lambda d: "browser.path" in d, "the file browser", 10)
    # On a busy machine the Ctrl+A can reach the field before the click has made it active, or a typed key can
    # be dropped: type the folder until the field holds it, press Return, and try again until its files are listed.
    for _ in range(5):
        a.click(*a.centre("browser.path"))
        time.sleep(STEP_S)
        a.xdo("key", "ctrl+a")
        a.xdo("type", "--delay", "20", str(target.parent))
        deadline = time.monotonic() + 5
        while a.probe().get("browser.path", {}).get("text") != str(target.parent) and time.monotonic() < deadline:
            time.sleep(0.1)
        if a.probe().get("browser.path", {}).get("text") != str(target.parent):
            continue
        a.xdo("key", "Return")
        deadline = time.monotonic() + 10
        while f"browser.file.{target.name}" not in a.probe() and time.monotonic() < deadline:
            time.sleep(0.1)
        if f"browser.file.{target.name}" in a.probe():
            break
    a.wait_probe(lambda d: f"browser.file.{target.name}" in d, "the BVH samples in the browser", 1)
    a.click(*a.centre(f"browser.file.{target.name}"))
    a.click(*a.centre("browser.open"))
    probe = a.wait_probe(lambda d: "retarget.map.LeftUpLeg" in d, "the map table", 30)
    assert probe["retarget.map.LeftUpLeg"]["text"] == "lfemur"
    x, y, w, h = (int(v) for v in probe["scene.viewport"]["xywh"])
    colour = np.array(SOURCE[:3]) / max(SOURCE[:3])

    def source_drawn(shot: np.ndarray) -> bool:
        scene = shot[y : y + h, x : x + w].astype(float)
        peak = scene.max(axis=2, keepdims=True)
        like = (np.abs(scene / np.maximum(peak, 1) - colour).max(axis=2) < 0.12) & (peak[..., 0] > 80)
        return int(like.sum()) > 200  # the blue source figure beside the target

    a.wait_screen(source_drawn, "the source drawn beside the target")
    a.click(*a.centre("files.header"))  # folded: the table's fields come into view
    a.wait_probe(lambda d: "files.open" not in d, "the files section folded", 10)
    x_line, y_line = a.centre("retarget.root_motion")  # over the panel, not the map table's own scrolling list:
    a.xdo("mousemove", str(x_line), str(y_line))  # the wheel scrolls the panel down to the button, as a user would
    for _ in range(40):
        if a.probe().get("retarget.save_motion", {}).get("visible"):
            break
        a.xdo("click", "5")
        time.sleep(0.1)
    a.wait_probe(lambda d: d.get("retarget.save_motion", {}).get("visible"), "Save retargeted motion", 10)
    a.click(*a.centre("retarget.save_motion"))
    out = tmp_path / "07_05-walk_on_bvh_example.bvh"  # the field's default: named after both, beside the source
    deadline = time.monotonic() + 10
    while not out.exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    a.quit()  # saved: no prompt
    skel, motion = load_bvh(out)
    assert [b.name for b in skel.bones] == [b.name for b in load_bvh(target)[0].bones]
    assert motion is not None and len(motion) == len(
        load_amc(sample("cmu_07/07_05-walk.amc"), load_asf(sample("cmu_07/07-walk.asf")))
    )


def test_a_click_on_the_view_cubes_front_face_gives_the_front_view(app) -> None:  # type: ignore[no-untyped-def]
    # The front face gave a raised view with the right face in front: the turn ImGuizmo animates
    # over 40 frames stopped when the window stopped drawing.
    a = app()
    d = a.wait_ready()
    x, y, w, _ = d["scene.viewport"]["xywh"]
    assert d["camera"]["yaw"] > 0.3 and d["camera"]["pitch"] > 0.1  # the start-up view: from the front right, above
    a.click(x + w - 66, 60)  # the front (+z) face, as the cube shows it from there
    got = a.wait_probe(lambda p: abs(p["camera"]["yaw"]) < 1e-9 and abs(p["camera"]["pitch"]) < 1e-9, "the front view")
    time.sleep(1.0)  # and it stays there while the window idles
    assert a.probe()["camera"] == got["camera"]
    a.quit()
