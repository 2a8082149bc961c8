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
uniform vec3 u_eye;
uniform float u_ambient;
in vec3 v_world;
in vec3 v_normal;
in vec4 v_color;
out vec4 f_color;

void main() {
    // Headlight: colour = base * (ambient + (1 - ambient) * max(n.v, 0)).
    vec3 n = normalize(v_normal);
    vec3 v = normalize(u_eye - v_world);
    float lit = u_ambient + (1.0 - u_ambient) * max(dot(n, v), 0.0);
    f_color = vec4(v_color.rgb * lit, v_color.a);
}
#endif
