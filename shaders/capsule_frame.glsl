// The frame of a capsule template (capsule.glsl, impostor.glsl): +Z along the axis from start to end
// (any direction when the ends coincide, a sphere), X and Y across it.

// The template offset o (in that frame) in world axes.
vec3 capsule_offset(vec3 start, vec3 end, vec3 o) {
    vec3 axis = end - start;
    float len = length(axis);
    vec3 z = len > 1e-8 ? axis / len : vec3(0.0, 1.0, 0.0);
    vec3 helper = abs(z.y) < 0.99 ? vec3(0.0, 1.0, 0.0) : vec3(1.0, 0.0, 0.0);
    vec3 x = normalize(cross(helper, z));
    vec3 y = cross(z, x);
    return x * o.x + y * o.y + z * o.z;
}
