#version 330
// The 3D portrait's mesh: one vertex per grid point of the source picture with its depth
// (millimetres), blended between frames a and b as their colours are. The geometry shader
// lifts and projects each triangle once it has decided whether it tears.
uniform float u_weight;   // 0: frame a, 1: frame b

in vec2 in_pixel;         // the grid point, source pixels (x right, y down)
in float in_z_a;          // its depth in frame a, mm (0: nothing there)
in vec2 in_uv_a;          // where its colour is in frame a
in float in_z_b;
in vec2 in_uv_b;

out vec2 v_pixel;
out float v_z;            // the blended depth (0: neither frame has one)
out vec2 v_uv_a;
out vec2 v_uv_b;

void main() {
    v_pixel = in_pixel;
    // where one frame has nothing (a matted subject's edge in a crossfade) the other's stands
    v_z = in_z_a <= 0.0 ? in_z_b : (in_z_b <= 0.0 ? in_z_a : mix(in_z_a, in_z_b, u_weight));
    v_uv_a = in_uv_a;
    v_uv_b = in_uv_b;
}
