"""The Output section: save the pose or the motion, a screenshot, joint axes, framing, fps."""

from __future__ import annotations

from imgui_bundle import imgui

from ik_viewer.viewer import intents as it
from ik_viewer.viewer.state import ViewerState

from .base import PanelBase

SAVE_TIPS = {
    "save": "The pose shown as a one-frame file: .amc, or .bvh (by the name's extension)",
    "save_motion": "The whole motion: .amc (frame numbers kept), .bvh, or glTF 2.0 .glb/.gltf "
    "(skeleton, skin, animation, a simple body; by the name's extension)",
}
"""The tooltips of the Save buttons."""


class OutputSection(PanelBase):
    """The Output section (a part of :class:`~ik_viewer.viewer.panel.Panel`)."""

    def _output(self, state: ViewerState, out: list[it.Intent]) -> None:
        if not self._section("Output", "output", False):
            return
        self.save_path, save = self._save_field("save", self.save_path, "Save pose")
        if save:
            out.append(it.SavePose(self.save_path))
        if state.motion is not None:
            self.motion_save_path, save = self._save_field("save_motion", self.motion_save_path, "Save motion")
            if save:
                out.append(it.SaveMotion(self.motion_save_path))
        self.shot_path, save = self._save_field("screenshot", self.shot_path, "Screenshot PNG")
        if save:
            out.append(it.Screenshot(self.shot_path))
        changed, b = imgui.checkbox("Joint axes", state.show_axes)
        if changed:
            out.append(it.ShowAxes(b))
        imgui.same_line()
        if imgui.button("Frame (F)"):
            out.append(it.FrameAll())
        imgui.same_line()
        if imgui.button("Reset view"):
            out.append(it.ResetCamera())
        frame_ms = 1000.0 / state.fps_measured if state.fps_measured else 0.0
        imgui.text(f"{state.fps_measured:.1f} fps  ({frame_ms:.2f} ms/frame)")

    def _save_field(self, key: str, path: str, button: str) -> tuple[str, bool]:
        """A file name field and the button beside it that saves there (tooltip: :data:`SAVE_TIPS`):
        the name as typed, and whether the button was pressed."""
        imgui.set_next_item_width(200 * self.scale)
        _, path = imgui.input_text(f"##{key}", path)
        imgui.same_line()
        pressed = bool(imgui.button(button))
        self.probe.item(f"output.{key}")
        if key in SAVE_TIPS and imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip(SAVE_TIPS[key])
        return path, pressed
