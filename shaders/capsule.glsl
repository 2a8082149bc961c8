// Bones: lit capsules, one instanced draw for the whole skeleton.
// Per vertex: a unit offset in a frame whose +Z runs along the bone, and which
// end (0 start, 1 end) the vertex belongs to. Per instance: start, end, radius, colour.
#version 330 core

#if defined VERTEX_SHADER
#include "capsule_frame.glsl"
uniform mat4 u_view_proj;
in vec4 in_offset_end;
in vec3 i_start;
in vec3 i_end;
in float i_radius;
in vec4 i_color;
out vec3 v_world;
out vec3 v_normal;
out vec4 v_color;

void main() {
    vec3 o = capsule_offset(i_start, i_end, in_offset_end.xyz);
    v_world = mix(i_start, i_end, in_offset_end.w) + i_radius * o;
    v_normal = o;
    v_color = i_color;
    gl_Position = u_view_proj * vec4(v_world, 1.0);
}
#endif

#if defined FRAGMENT_SHADER
#include "lit.glsl"  // the headlight, shared by capsule.glsl and sphere.glsl
#endif
