#version 330
// Tearing: a triangle whose corners differ in depth by more than u_tear of the nearest one
// spans a depth discontinuity (a head in front of a wall), not a surface, and is dropped; so
// is one with a corner that has no depth. The mesh opens there instead of stretching a rubber
// sheet from the subject to the background, and what lies behind shows through.
layout(triangles) in;
layout(triangle_strip, max_vertices = 3) out;

uniform float u_tear;

in float v_z[];
in vec2 v_uv_a[];
in vec2 v_uv_b[];
out vec2 g_uv_a;
out vec2 g_uv_b;

void main() {
    float near = min(v_z[0], min(v_z[1], v_z[2]));
    float far = max(v_z[0], max(v_z[1], v_z[2]));
    if (near <= 0.0 || far > near * (1.0 + u_tear)) return;
    for (int i = 0; i < 3; i++) {
        gl_Position = gl_in[i].gl_Position;
        g_uv_a = v_uv_a[i];
        g_uv_b = v_uv_b[i];
        EmitVertex();
    }
    EndPrimitive();
}
