// Capsules and spheres (a sphere is a capsule whose ends coincide), ray-cast per pixel
// and anti-aliased analytically: one sample per pixel, no MSAA.
//
// Each instance draws the back faces of a box around its capsule, widened by
// u_margin_px pixels. Per fragment, the eye ray's closest approach to the
// capsule's axis segment gives the signed distance to the silhouette,
// s = distance - radius (negative inside), in world units; divided by the
// size of a pixel at that depth it gives the pixel's coverage,
// clamp(0.5 - s / pixel, 0, 1), written as alpha (blended over what is
// behind: the renderer draws far instances first). Inside, the ray's hit on
// the capsule gives the normal and the depth; on the outer fringe the closest
// approach point does (its normal is side-on, so it is lit like a silhouette).
// u_aa = 0 turns the fringe off: coverage is then 0 or 1.
#version 330 core

#if defined VERTEX_SHADER
#include "capsule_frame.glsl"
uniform mat4 u_view_proj;
uniform vec3 u_eye;
uniform vec3 u_forward;
uniform float u_px_per_unit;  // pixels per world unit at depth 1 (viewport height / (2 tan(fov/2)))
uniform float u_margin_px;
in vec4 in_offset_end;  // a box corner: unit offset (x, y across, z along the axis), which end (0 or 1)
in vec3 i_start;
in vec3 i_end;
in float i_radius;
in vec4 i_color;
out vec3 v_world;
flat out vec3 v_start;
flat out vec3 v_end;
flat out float v_radius;
flat out vec4 v_color;

void main() {
    // The farthest point has the largest pixels: a margin of u_margin_px there is at least that everywhere.
    float depth = max(dot(i_start - u_eye, u_forward), dot(i_end - u_eye, u_forward)) + i_radius;
    float r = i_radius + u_margin_px * max(depth, 1e-4) / u_px_per_unit;
    vec3 o = capsule_offset(i_start, i_end, in_offset_end.xyz);
    v_world = mix(i_start, i_end, in_offset_end.w) + r * o;
    v_start = i_start;
    v_end = i_end;
    v_radius = i_radius;
    v_color = i_color;
    gl_Position = u_view_proj * vec4(v_world, 1.0);
}
#endif

#if defined FRAGMENT_SHADER
#include "headlight.glsl"
uniform mat4 u_view_proj;
uniform vec3 u_eye;
uniform vec3 u_forward;
uniform float u_px_per_unit;
uniform float u_aa;  // 1: analytic anti-aliasing; 0: hard edges
uniform float u_depth_scale;  // 1; smaller over a character's mesh: the bones' depths squeezed in front of it
in vec3 v_world;
flat in vec3 v_start;
flat in vec3 v_end;
flat in float v_radius;
flat in vec4 v_color;
out vec4 f_color;

// Distance along the unit ray (ro, rd) to its first hit of the sphere (c, r), or -1.
float ray_sphere(vec3 ro, vec3 rd, vec3 c, float r) {
    vec3 oc = ro - c;
    float b = dot(oc, rd);
    float h = b * b - (dot(oc, oc) - r * r);
    return h < 0.0 ? -1.0 : -b - sqrt(h);
}

// Distance along the unit ray to its first hit of the capsule (a, b, r), or -1.
float ray_capsule(vec3 ro, vec3 rd, vec3 a, vec3 b, float r) {
    vec3 ba = b - a;
    vec3 oa = ro - a;
    float baba = dot(ba, ba);
    float bard = dot(ba, rd);
    float baoa = dot(ba, oa);
    float k2 = baba - bard * bard;
    if (k2 > 1e-6 * baba) {  // the side of the cylinder (not seen end-on)
        float k1 = baba * dot(oa, rd) - baoa * bard;
        float k0 = baba * dot(oa, oa) - baoa * baoa - r * r * baba;
        float h = k1 * k1 - k2 * k0;
        if (h >= 0.0) {
            float t = (-k1 - sqrt(h)) / k2;
            float y = baoa + t * bard;
            if (y > 0.0 && y < baba) return t;
        }
    }
    float ta = ray_sphere(ro, rd, a, r);
    float tb = ray_sphere(ro, rd, b, r);
    if (ta < 0.0) return tb;
    if (tb < 0.0) return ta;
    return min(ta, tb);
}

void main() {
    vec3 ro = u_eye;
    vec3 rd = normalize(v_world - u_eye);
    // Closest approach of the ray (ro + t rd) and the axis segment (a + s e), s in [0, 1].
    vec3 a = v_start;
    vec3 e = v_end - v_start;
    vec3 w = ro - a;
    float ee = dot(e, e);
    float de = dot(rd, e);
    float dw = dot(rd, w);
    float denom = ee - de * de;
    float s = denom > 1e-12 * max(ee, 1e-30) ? clamp((dot(e, w) - dw * de) / denom, 0.0, 1.0) : 0.0;
    float t = s * de - dw;
    vec3 q = a + s * e;
    vec3 p = ro + t * rd;
    float dist = length(p - q);
    float pixel = max(dot(p - ro, u_forward), 1e-6) / u_px_per_unit;  // world size of a pixel there
    float edge = (dist - v_radius) / pixel;  // signed distance to the silhouette, pixels
    float coverage = u_aa > 0.5 ? clamp(0.5 - edge, 0.0, 1.0) : float(edge < 0.0);
    if (coverage <= 0.0) discard;
    if (edge < 0.0) {
        float th = ray_capsule(ro, rd, v_start, v_end, v_radius);
        if (th > 0.0) {
            p = ro + th * rd;
            q = a + clamp(dot(p - a, e) / max(ee, 1e-30), 0.0, 1.0) * e;
        }
    }
    vec3 n = normalize(p - q);
    vec4 clip = u_view_proj * vec4(p, 1.0);
    gl_FragDepth = u_depth_scale * clamp(0.5 * clip.z / clip.w + 0.5, 0.0, 1.0);
    f_color = vec4(headlight(v_color.rgb, n, -rd), v_color.a * coverage);
}
#endif
