// A character's meshes: linear-blend skinning in the vertex stage, base colour x texture, the headlight.
// Per vertex: position and normal (bind space, or the node's space unskinned), texture coordinates,
// INFLUENCES joints (indices into the skin's joints, as floats) and their weights (summing to 1, or all 0):
// 4 (JOINTS_0) or 8 (JOINTS_1 too), one program each, chosen per primitive (the shader runs every line
// of a branch on llvmpipe, taken or not, so a second set of zero weights would cost as much as a used one).
// The joint matrices (display metres) are one uniform buffer, written once a frame; each primitive's draw binds
// the range of its skin's joints to the block (at most MAX_JOINTS, a uniform block's guaranteed 16 KB).
#version 330 core
#ifndef INFLUENCES
#define INFLUENCES 8
#endif

#if defined VERTEX_SHADER
uniform mat4 u_view_proj;
uniform mat4 u_model;  // an unskinned primitive's matrix (a skinned one's, for a vertex without weights)
uniform bool u_skinned;
layout(std140) uniform Joints {
    mat4 u_joint[256];  // MAX_JOINTS of ik_viewer/viewer/character.py
};
in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;
in vec4 in_joints0;
in vec4 in_weights0;
#if INFLUENCES > 4
in vec4 in_joints1;
in vec4 in_weights1;
#endif
out vec3 v_world;
out vec3 v_normal;
out vec2 v_uv;

mat4 joint(float j) {
    return u_joint[int(j + 0.5)];
}

void main() {
    mat4 m = u_model;
    float total = dot(in_weights0, vec4(1.0));
#if INFLUENCES > 4
    total += dot(in_weights1, vec4(1.0));
#endif
    if (u_skinned && total > 0.0) {
        m = in_weights0.x * joint(in_joints0.x) + in_weights0.y * joint(in_joints0.y)
          + in_weights0.z * joint(in_joints0.z) + in_weights0.w * joint(in_joints0.w);
#if INFLUENCES > 4
        m += in_weights1.x * joint(in_joints1.x) + in_weights1.y * joint(in_joints1.y)
           + in_weights1.z * joint(in_joints1.z) + in_weights1.w * joint(in_joints1.w);
#endif
    }
    vec4 world = m * vec4(in_position, 1.0);
    v_world = world.xyz;
    v_normal = mat3(m) * in_normal;
    v_uv = in_uv;
    gl_Position = u_view_proj * world;
}
#endif

#if defined FRAGMENT_SHADER
#include "headlight.glsl"
uniform vec3 u_eye;
uniform vec4 u_colour;  // the material's base colour, linear
uniform vec3 u_colour_srgb;  // its rgb ^ (1 / 2.2)
uniform sampler2D u_texture;  // the base-colour texture, sRGB (a white texel when the material has none)
uniform int u_alpha_mode;  // 0 opaque, 1 mask, 2 blend
uniform float u_cutoff;
in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
out vec4 f_color;

// The colour is the texel made linear (^2.2), times the base colour, lit by the headlight (a factor), made
// sRGB again (^(1/2.2)): (c t^2.2 light)^(1/2.2) = t c^(1/2.2) light^(1/2.2), one power a pixel instead of six.
void main() {
    vec4 t = texture(u_texture, v_uv);
    float a = u_colour.a * t.a;
    if (u_alpha_mode == 1 && a < u_cutoff) discard;
    float alpha = u_alpha_mode == 2 ? a : 1.0;
    vec3 n = normalize(v_normal);
    if (!gl_FrontFacing) n = -n;  // a double-sided material's back faces
    float light = headlight(vec3(1.0), n, normalize(u_eye - v_world)).r;
    f_color = vec4(t.rgb * u_colour_srgb * pow(light, 1.0 / 2.2), alpha);
}
#endif
