// The fragment stage of the mesh programs, capsule.glsl and sphere.glsl, which include it.
#include "headlight.glsl"
uniform vec3 u_eye;
in vec3 v_world;
in vec3 v_normal;
in vec4 v_color;
out vec4 f_color;

void main() {
    f_color = vec4(headlight(v_color.rgb, normalize(v_normal), normalize(u_eye - v_world)), v_color.a);
}
