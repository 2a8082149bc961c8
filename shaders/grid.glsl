// The ground grid: lines on the plane y = u_ground_y, fading out with distance.
#version 330 core

#if defined VERTEX_SHADER
uniform mat4 u_view_proj;
uniform float u_ground_y;
in vec2 in_xz;
out vec3 v_world;

void main() {
    v_world = vec3(in_xz.x, u_ground_y, in_xz.y);
    gl_Position = u_view_proj * vec4(v_world, 1.0);
}
#endif

#if defined FRAGMENT_SHADER
uniform vec4 u_color;
uniform vec2 u_fade;  // distance where fading starts and where the grid vanishes
in vec3 v_world;
out vec4 f_color;

void main() {
    float d = length(v_world.xz);
    float a = 1.0 - smoothstep(u_fade.x, u_fade.y, d);
    f_color = vec4(u_color.rgb, u_color.a * a);
}
#endif
