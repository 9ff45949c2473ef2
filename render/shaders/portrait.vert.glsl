#version 330
// The 3D portrait's mesh: one vertex per grid point of the source picture, lifted to its depth
// (millimetres, blended between frames a and b as their colours are), turned about the pivot
// by the view, and projected through the source camera's own intrinsics, so that the front
// view (yaw 0, pitch 0) puts every vertex back on its own pixel.
uniform vec2 u_size;      // source picture in pixels
uniform vec2 u_focal;     // fx, fy in pixels
uniform float u_pivot;    // depth the camera orbits about, mm
uniform mat3 u_turn;      // the view's rotation of the scene about the pivot
uniform float u_weight;   // 0: frame a, 1: frame b
uniform vec2 u_clip;      // near, far planes, mm

in vec2 in_pixel;         // the grid point, source pixels (x right, y down)
in float in_z_a;          // its depth in frame a, mm (0: nothing there)
in vec2 in_uv_a;          // where its colour is in frame a
in float in_z_b;
in vec2 in_uv_b;

out float v_z;            // the blended depth before turning: what tearing compares
out vec2 v_uv_a;
out vec2 v_uv_b;

void main() {
    float z = mix(in_z_a, in_z_b, u_weight);
    if (in_z_a <= 0.0 || in_z_b <= 0.0) z = 0.0;
    vec2 centre = 0.5 * u_size;
    vec3 p = vec3((in_pixel - centre) / u_focal * z, z);
    vec3 q = u_turn * (p - vec3(0.0, 0.0, u_pivot)) + vec3(0.0, 0.0, u_pivot);
    float depth = max(q.z, 1e-3);
    vec2 image = q.xy / depth * u_focal + centre;        // pixels in the source picture
    vec2 ndc = image / u_size * 2.0 - 1.0;
    float n = u_clip.x, f = u_clip.y;
    float clip_z = ((f + n) * depth - 2.0 * f * n) / (f - n);
    gl_Position = vec4(ndc * depth, clip_z, depth);  // image row 0 at framebuffer row 0
    v_z = z;
    v_uv_a = in_uv_a;
    v_uv_b = in_uv_b;
}
