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
uniform vec3 u_eye;
uniform float u_ambient;
in vec3 v_world;
in vec3 v_normal;
in vec4 v_color;
out vec4 f_color;

void main() {
    // Same headlight as capsule.glsl; the centre of a sphere shows its base colour.
    vec3 n = normalize(v_normal);
    vec3 v = normalize(u_eye - v_world);
    float lit = u_ambient + (1.0 - u_ambient) * max(dot(n, v), 0.0);
    f_color = vec4(v_color.rgb * lit, v_color.a);
}
#endif
