// The headlight shared by the lit programs: colour = base * (ambient + (1 - ambient) * max(n.v, 0)),
// so a surface facing the eye (the centre of a sphere) shows its base colour.
uniform float u_ambient;

vec3 headlight(vec3 base, vec3 n, vec3 v) {
    return base * (u_ambient + (1.0 - u_ambient) * max(dot(n, v), 0.0));
}
