#version 330
// Lifts each triangle to its depth, turns it about the pivot by the view and projects it
// through the source camera's own intrinsics (the front view puts every vertex back on its own
// pixel).
//
// Tearing: a triangle whose corners differ in depth by more than u_tear of the nearest one
// spans a depth discontinuity (a head in front of a wall), not a surface. It is not stretched
// into a rubber sheet: its far corners are pulled to its near depth, every corner takes its own
// pixel's colour, and it is marked torn, so the fragment shader keeps only its pixels that are
// not far themselves (the body's part of the cell, to the pixel, whatever the mesh step) and
// the rest shows what lies behind. A triangle with a corner that has no depth is dropped.
//
// Seams: filled vertices take their colour from the wall they were filled from, and two
// neighbours may have been filled from opposite sides of a body; a triangle between them would
// spread the whole body's picture across one cell as a streak. Where a triangle's colour
// positions lie further apart than u_seam, it takes its first corner's colour throughout.
layout(triangles) in;
layout(triangle_strip, max_vertices = 3) out;

uniform vec2 u_size;      // source picture in pixels
uniform vec2 u_focal;     // fx, fy in pixels
uniform float u_pivot;    // depth the camera orbits about, mm
uniform mat3 u_turn;      // the view's rotation of the scene about the pivot
uniform vec2 u_clip;      // near, far planes, mm
uniform float u_tear;
uniform vec2 u_seam;      // in uv: a few cells

in vec2 v_pixel[];
in float v_z[];
in vec2 v_uv_a[];
in vec2 v_uv_b[];
out vec2 g_uv_a;
out vec2 g_uv_b;
flat out float g_near;    // > 0 on a torn triangle: the depth its pixels must lie near

void main() {
    float near = min(v_z[0], min(v_z[1], v_z[2]));
    float far = max(v_z[0], max(v_z[1], v_z[2]));
    if (near <= 0.0) return;
    float limit = near * (1.0 + u_tear);
    bool torn = far > limit;
    vec2 centre = 0.5 * u_size;
    bvec2 seam_a = greaterThan(max(abs(v_uv_a[0] - v_uv_a[1]), max(abs(v_uv_a[1] - v_uv_a[2]),
                                                               abs(v_uv_a[0] - v_uv_a[2]))), u_seam);
    bvec2 seam_b = greaterThan(max(abs(v_uv_b[0] - v_uv_b[1]), max(abs(v_uv_b[1] - v_uv_b[2]),
                                                               abs(v_uv_b[0] - v_uv_b[2]))), u_seam);
    for (int i = 0; i < 3; i++) {
        float z = (torn && v_z[i] > limit) ? near : v_z[i];
        vec3 p = vec3((v_pixel[i] - centre) / u_focal * z, z);
        vec3 q = u_turn * (p - vec3(0.0, 0.0, u_pivot)) + vec3(0.0, 0.0, u_pivot);
        float depth = max(q.z, 1e-3);
        vec2 ndc = (q.xy / depth * u_focal + centre) / u_size * 2.0 - 1.0;
        float n = u_clip.x, f = u_clip.y;
        // image row 0 at framebuffer row 0, as the flat renderer keeps it
        gl_Position = vec4(ndc * depth, ((f + n) * depth - 2.0 * f * n) / (f - n), depth);
        g_uv_a = torn ? v_pixel[i] / u_size : (any(seam_a) ? v_uv_a[0] : v_uv_a[i]);
        g_uv_b = torn ? v_pixel[i] / u_size : (any(seam_b) ? v_uv_b[0] : v_uv_b[i]);
        g_near = torn ? limit : 0.0;
        EmitVertex();
    }
    EndPrimitive();
}
