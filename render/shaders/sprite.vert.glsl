#version 330
// One sprite instance: a quad over the canvas rectangle i_rect (x0, y0, x1, y1, pixels, y down
// from the first framebuffer row) that holds both crops of a crossfade. Corners come from
// gl_VertexID (a 4-vertex triangle strip).
uniform vec2 u_canvas;

in vec4 i_rect;
in vec4 i_a;       // crop a: origin x, y on the canvas; layer; flipped (0 or 1)
in vec2 i_a_size;  // crop a's width and height in pixels
in vec4 i_b;
in vec2 i_b_size;
in float i_weight; // 0: all a, 1: all b

flat out vec4 v_a;
flat out vec2 v_a_size;
flat out vec4 v_b;
flat out vec2 v_b_size;
flat out float v_weight;

void main() {
    vec2 corner = vec2(gl_VertexID & 1, (gl_VertexID >> 1) & 1);
    vec2 p = mix(i_rect.xy, i_rect.zw, corner);
    v_a = i_a;
    v_a_size = i_a_size;
    v_b = i_b;
    v_b_size = i_b_size;
    v_weight = i_weight;
    gl_Position = vec4(p / u_canvas * 2.0 - 1.0, 0.0, 1.0);
}
