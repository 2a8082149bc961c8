"""Drawing a character's skinned meshes with moderngl (``shaders/skinned.glsl``). Reads the scene, never the state.

Each part (a glTF primitive) is a vertex and an index buffer, made once per
:class:`~ik_viewer.viewer.character.Character`, with its base-colour texture (mipmapped,
repeating). Each frame the joint matrices of :class:`~ik_viewer.viewer.character.CharacterPose`
go into one float texture (a row of four texels per joint), written once; the vertex shader
blends them. Opaque and masked parts are drawn first, then the blended ones (without writing
depth). A single-sided material's back faces are culled.
"""

from __future__ import annotations

from typing import cast

import moderngl
import numpy as np

from ik_viewer.viewer.character import Character, CharacterPose, MeshPart

from .shaders import load_program

VERTEX_FORMAT = ("3f 3f 2f 4f 4f 4f 4f", "in_position", "in_normal", "in_uv", "in_joints0", "in_joints1",
                 "in_weights0", "in_weights1")  # fmt: skip
"""The rows of :attr:`~ik_viewer.viewer.character.MeshPart.vertices`."""
ALPHA_MODES = {"OPAQUE": 0, "MASK": 1, "BLEND": 2}
JOINT_UNIT, TEXTURE_UNIT = 0, 1


class MeshDraw:
    """The GL objects of one character's meshes on one context (made again when the character changes)."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.prog = load_program(ctx, "skinned")
        self.character: Character | None = None
        self._parts: list[tuple[MeshPart, moderngl.VertexArray, moderngl.Buffer, moderngl.Buffer]] = []
        self._textures: list[moderngl.Texture] = []
        self._joints: moderngl.Texture | None = None
        self._white = ctx.texture((1, 1), 4, b"\xff\xff\xff\xff")

    def _uniform(self, name: str) -> moderngl.Uniform:
        return cast(moderngl.Uniform, self.prog[name])

    def _upload(self, character: Character) -> None:
        self._free()
        ctx = self.ctx
        for part in character.parts:
            vbo = ctx.buffer(np.ascontiguousarray(part.vertices).tobytes())
            ibo = ctx.buffer(np.ascontiguousarray(part.triangles).tobytes())
            vao = ctx.vertex_array(self.prog, [(vbo, *VERTEX_FORMAT)], index_buffer=ibo, index_element_size=4)
            self._parts.append((part, vao, vbo, ibo))
        for image in character.textures:
            h, w = image.shape[:2]
            tex = ctx.texture((w, h), 4, np.ascontiguousarray(image).tobytes())
            tex.build_mipmaps()
            tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
            tex.repeat_x = tex.repeat_y = True
            self._textures.append(tex)
        self._joints = ctx.texture((4, max(character.joint_count, 1)), 4, dtype="f4")
        self._joints.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.character = character

    def draw(
        self,
        pose: CharacterPose,
        framebuffer: moderngl.Framebuffer,
        mvp_bytes: bytes,
        eye: tuple[float, float, float],
        ambient: float,
    ) -> None:
        """Draw every part at ``pose`` (depth test on; the caller set the framebuffer, viewport and blending)."""
        if pose.character is not self.character:
            self._upload(pose.character)
        assert self._joints is not None
        ctx = self.ctx
        if len(pose.joints):
            self._joints.write(np.ascontiguousarray(np.swapaxes(pose.joints, 1, 2), dtype=np.float32).tobytes())
        self._joints.use(JOINT_UNIT)
        self._uniform("u_view_proj").write(mvp_bytes)
        self._uniform("u_eye").value = eye
        self._uniform("u_ambient").value = ambient
        self._uniform("u_joints").value = JOINT_UNIT
        self._uniform("u_texture").value = TEXTURE_UNIT
        fb = framebuffer
        for blended in (False, True):
            if blended:
                fb.depth_mask = False
            for k, (part, vao, _, _) in enumerate(self._parts):
                if (part.alpha_mode == "BLEND") != blended:
                    continue
                if part.double_sided:
                    ctx.disable(moderngl.CULL_FACE)
                else:
                    ctx.enable(moderngl.CULL_FACE)
                    ctx.cull_face = "back"
                (self._textures[part.texture] if part.texture >= 0 else self._white).use(TEXTURE_UNIT)
                self._uniform("u_model").write(np.ascontiguousarray(pose.meshes[k].T, dtype=np.float32).tobytes())
                self._uniform("u_skinned").value = part.joint_base >= 0
                self._uniform("u_joint_base").value = max(part.joint_base, 0)
                self._uniform("u_textured").value = part.texture >= 0
                self._uniform("u_colour").value = tuple(float(x) for x in part.colour)
                self._uniform("u_alpha_mode").value = ALPHA_MODES[part.alpha_mode]
                self._uniform("u_cutoff").value = float(part.alpha_cutoff)
                vao.render(moderngl.TRIANGLES)
            if blended:
                fb.depth_mask = True
        ctx.disable(moderngl.CULL_FACE)

    def _free(self) -> None:
        for _, vao, vbo, ibo in self._parts:
            for obj in (vao, vbo, ibo):
                obj.release()
        for tex in self._textures:
            tex.release()
        if self._joints is not None:
            self._joints.release()
        self._parts, self._textures, self._joints, self.character = [], [], None, None

    def release(self) -> None:
        """Free every GL object made here."""
        self._free()
        self._white.release()
        self.prog.release()
