"""The Output section: save the pose or the motion (a field with the whole path, Save, Save as...),
a screenshot, joint axes, a character's mesh and bones shown or hidden, framing, fps."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from imgui_bundle import imgui

from ik_viewer.viewer import intents as it
from ik_viewer.viewer.state import ViewerState

from .base import DIM_COLOR, PanelBase

SAVE_TIPS = {
    "save": "The pose shown as a one-frame file: .amc, or .bvh (by the name's extension)",
    "save_motion": "The whole motion: .amc (frame numbers kept), .bvh, or glTF 2.0 .glb/.gltf "
    "(skeleton, skin, animation, a simple body; by the name's extension)",
    "screenshot": "The window as a PNG",
}
"""The tooltips of the Save buttons."""


class OutputSection(PanelBase):
    """The Output section (a part of :class:`~ik_viewer.viewer.panel.Panel`)."""

    def _output(self, state: ViewerState, out: list[it.Intent]) -> None:
        if not self._section("Output", "output", False):
            return
        self.save_path = self._save_row("save", "pose", self.save_path, "Save pose", it.SavePose, out)
        if state.motion is not None:
            self.motion_save_path = self._save_row(
                "save_motion", "motion", self.motion_save_path, "Save motion", it.SaveMotion, out
            )
        self.shot_path = self._save_row("screenshot", "shot", self.shot_path, "Screenshot", it.Screenshot, out)
        changed, b = imgui.checkbox("Joint axes", state.show_axes)
        if changed:
            out.append(it.ShowAxes(b))
        if state.character is not None:  # a glTF character: its mesh, the bones over it, either hidden
            imgui.same_line()
            if self.probe.record("output.show_mesh", imgui.checkbox("Show mesh", state.show_mesh)[0]):
                out.append(it.ShowMesh(not state.show_mesh))
            imgui.same_line()
            if self.probe.record("output.show_bones", imgui.checkbox("Show bones", state.show_bones)[0]):
                out.append(it.ShowBones(not state.show_bones))
        imgui.same_line()
        if imgui.button("Frame (F)"):
            out.append(it.FrameAll())
        imgui.same_line()
        if imgui.button("Home view"):
            out.append(it.ResetCamera())
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip("The start-up view's direction and distance, on the skeleton where it is now (Home)")
        frame_ms = 1000.0 / state.fps_measured if state.fps_measured else 0.0
        imgui.text(f"{state.fps_measured:.1f} fps  ({frame_ms:.2f} ms/frame)")

    def _save_row(
        self, key: str, purpose: str, path: str, button: str, make: Callable[[str], it.Intent], out: list[it.Intent]
    ) -> str:
        """A field with the whole path to write (the loaded file's own name in its folder), the
        button that saves there (asking before it replaces a file) and Save as... (the file browser in
        write mode); returns the path as typed."""
        imgui.set_next_item_width(-1)
        _, path = imgui.input_text(f"##{key}", path)
        self.probe.item(f"output.{key}.path", text=path)
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip) and path:
            imgui.set_tooltip(path)
        if self.probe.record(f"output.{key}", imgui.button(f"{button}##{key}")):
            self._save_to(path, make(path), out)
        if key in SAVE_TIPS and imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip(SAVE_TIPS[key])
        imgui.same_line()
        if self.probe.record(f"output.{key}.as", imgui.button(f"Save as...##{key}")):
            self._open_save_browser(purpose, path)
        imgui.same_line()
        imgui.text_colored(DIM_COLOR, Path(path).name if path else "")
        return path
