// Joints, pins and the target: lit spheres, one instanced draw.
// Per vertex: a point of the unit sphere (also its normal). Per instance: centre, radius, colour.
#version 330 core

#if defined VERTEX_SHADER
uniform mat4 u_view_proj;
in vec3 in_pos;
in vec3 i_center;
in float i_radius;
in vec4 i_color;
out vec3 v_world;
out vec3 v_normal;
out vec4 v_color;

void main() {
    v_world = i_center + i_radius * in_pos;
    v_normal = in_pos;
    v_color = i_color;
    gl_Position = u_view_proj * vec4(v_world, 1.0);
}
#endif

#if defined FRAGMENT_SHADER
#include "lit.glsl"  // the headlight, shared by capsule.glsl and sphere.glsl
#endif
