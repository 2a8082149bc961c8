// Bones: lit capsules, one instanced draw for the whole skeleton.
// Per vertex: a unit offset in a frame whose +Z runs along the bone, and which
// end (0 start, 1 end) the vertex belongs to. Per instance: start, end, radius, colour.
#version 330 core

#if defined VERTEX_SHADER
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
    vec3 axis = i_end - i_start;
    float len = length(axis);
    vec3 z = len > 1e-8 ? axis / len : vec3(0.0, 1.0, 0.0);
    vec3 helper = abs(z.y) < 0.99 ? vec3(0.0, 1.0, 0.0) : vec3(1.0, 0.0, 0.0);
    vec3 x = normalize(cross(helper, z));
    vec3 y = cross(z, x);
    vec3 o = x * in_offset_end.x + y * in_offset_end.y + z * in_offset_end.z;
    v_world = mix(i_start, i_end, in_offset_end.w) + i_radius * o;
    v_normal = o;
    v_color = i_color;
    gl_Position = u_view_proj * vec4(v_world, 1.0);
}
#endif

#if defined FRAGMENT_SHADER
#include "lit.glsl"  // the headlight, shared by capsule.glsl and sphere.glsl
#endif
