"""Drawing a character's skinned meshes with moderngl (``shaders/skinned.glsl``). Reads the scene, never the state.

Each part (a glTF primitive) is a vertex and an index buffer, made once per
:class:`~ik_viewer.viewer.character.Character`, with its base-colour texture (mipmapped,
repeating). Each frame the joint matrices of :class:`~ik_viewer.viewer.character.CharacterPose`
go into one uniform buffer, written once (each skin's start aligned as the driver requires);
each part's draw binds its skin's range to the shader's ``Joints`` block, and the vertex
shader blends them. Opaque and masked parts are drawn first, then the blended ones (without writing
depth). A single-sided material's back faces are culled.
"""

from __future__ import annotations

from typing import cast

import moderngl
import numpy as np

from ik_viewer.viewer.character import MAX_INFLUENCES, MAX_JOINTS, Character, CharacterPose, MeshPart

from .shaders import load_program

VERTEX_FORMAT = ("3f 3f 2f 4f 4f 4f 4f", "in_position", "in_normal", "in_uv", "in_joints0", "in_joints1",
                 "in_weights0", "in_weights1")  # fmt: skip
"""The rows of :attr:`~ik_viewer.viewer.character.MeshPart.vertices`."""
VERTEX_FORMAT_4 = ("3f 3f 2f 4f 16x 4f 16x", "in_position", "in_normal", "in_uv", "in_joints0", "in_weights0")
"""The same rows read by the program of 4 influences (the zero columns of ``JOINTS_1`` skipped)."""
ALPHA_MODES = {"OPAQUE": 0, "MASK": 1, "BLEND": 2}
JOINT_BLOCK, TEXTURE_UNIT = 0, 1
MAT4_BYTES = 64


class MeshDraw:
    """The GL objects of one character's meshes on one context (made again when the character changes)."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.progs = {n: load_program(ctx, "skinned", {"INFLUENCES": n}) for n in (4, MAX_INFLUENCES)}
        """The program of each number of influences (:attr:`~ik_viewer.viewer.character.MeshPart.influences`)."""
        self.character: Character | None = None
        self._parts: list[tuple[MeshPart, moderngl.VertexArray, moderngl.Buffer, moderngl.Buffer]] = []
        self._textures: list[moderngl.Texture] = []
        self._joints: moderngl.Buffer | None = None
        self._rows: np.ndarray = np.zeros(0, dtype=np.int64)  # the buffer's row of each of pose.joints
        self._skin_offsets: list[int] = []  # each skin's first byte in the buffer
        self._white = ctx.texture((1, 1), 4, b"\xff\xff\xff\xff")

    @staticmethod
    def _uniform(prog: moderngl.Program, name: str) -> moderngl.Uniform:
        return cast(moderngl.Uniform, prog[name])

    def _upload(self, character: Character) -> None:
        self._free()
        ctx = self.ctx
        for part in character.parts:
            vbo = ctx.buffer(np.ascontiguousarray(part.vertices).tobytes())
            ibo = ctx.buffer(np.ascontiguousarray(part.triangles).tobytes())
            fmt = VERTEX_FORMAT if part.influences > 4 else VERTEX_FORMAT_4
            prog = self.progs[MAX_INFLUENCES if part.influences > 4 else 4]
            vao = ctx.vertex_array(prog, [(vbo, *fmt)], index_buffer=ibo, index_element_size=4)
            self._parts.append((part, vao, vbo, ibo))
        for image in character.textures:
            h, w = image.shape[:2]
            tex = ctx.texture((w, h), 4, np.ascontiguousarray(image).tobytes())
            tex.build_mipmaps()
            tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
            tex.repeat_x = tex.repeat_y = True
            self._textures.append(tex)
        align = max(int(ctx.info.get("GL_UNIFORM_BUFFER_OFFSET_ALIGNMENT") or 256), MAT4_BYTES)
        step = -(-align // MAT4_BYTES)  # rows
        rows: list[int] = []
        offsets: list[int] = []
        at = 0
        for skin in character.binding.skins:
            offsets.append(at * MAT4_BYTES)
            rows.extend(range(at, at + len(skin)))
            at += -(-max(len(skin), 1) // step) * step
        self._rows = np.array(rows, dtype=np.int64)
        self._skin_offsets = offsets
        self._joints = ctx.buffer(reserve=max(at, 1) * MAT4_BYTES + MAX_JOINTS * MAT4_BYTES, dynamic=True)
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
            rows = np.zeros((int(self._rows.max()) + 1, 4, 4), dtype=np.float32)
            rows[self._rows] = np.swapaxes(pose.joints, 1, 2)  # std140 mat4: its columns, one after another
            self._joints.write(rows.tobytes())
        for prog in self.progs.values():  # the same for every part
            cast(moderngl.UniformBlock, prog["Joints"]).binding = JOINT_BLOCK
            self._uniform(prog, "u_view_proj").write(mvp_bytes)
            self._uniform(prog, "u_eye").value = eye
            self._uniform(prog, "u_ambient").value = ambient
            self._uniform(prog, "u_texture").value = TEXTURE_UNIT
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
                prog = vao.program
                self._uniform(prog, "u_model").write(np.ascontiguousarray(pose.meshes[k].T, dtype=np.float32).tobytes())
                skinned = part.joint_base >= 0 and part.primitive.skin is not None
                self._uniform(prog, "u_skinned").value = skinned
                offset = self._skin_offsets[part.primitive.skin] if skinned and part.primitive.skin is not None else 0
                self._joints.bind_to_uniform_block(JOINT_BLOCK, offset=offset, size=MAX_JOINTS * MAT4_BYTES)
                self._uniform(prog, "u_colour").value = tuple(float(x) for x in part.colour)
                self._uniform(prog, "u_colour_srgb").value = tuple(float(x) ** (1 / 2.2) for x in part.colour[:3])
                self._uniform(prog, "u_alpha_mode").value = ALPHA_MODES[part.alpha_mode]
                self._uniform(prog, "u_cutoff").value = float(part.alpha_cutoff)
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
        for prog in self.progs.values():
            prog.release()
