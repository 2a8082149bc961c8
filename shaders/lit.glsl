// The fragment stage of the lit programs, capsule.glsl and sphere.glsl, which include it.
// Headlight: colour = base * (ambient + (1 - ambient) * max(n.v, 0)), so a surface
// facing the eye (the centre of a sphere) shows its base colour.
uniform vec3 u_eye;
uniform float u_ambient;
in vec3 v_world;
in vec3 v_normal;
in vec4 v_color;
out vec4 f_color;

void main() {
    vec3 n = normalize(v_normal);
    vec3 v = normalize(u_eye - v_world);
    float lit = u_ambient + (1.0 - u_ambient) * max(dot(n, v), 0.0);
    f_color = vec4(v_color.rgb * lit, v_color.a);
}
