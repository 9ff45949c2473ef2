#version 330
// The portrait's colour: frame a and frame b at the vertex's colour positions, crossfaded.
// On a torn triangle (g_near > 0) a pixel whose own depth is far is not the body's: it is left
// to the layer behind. An unmeasured one is kept: stereo's holes at an edge take in the body's
// outermost pixels, and a cell's worth of the wall moving with the body is the lesser fault.
// BLEND is defined by the renderer: 0 reads frame a only (llvmpipe pays for every texture read
// a frame, even one a uniform weight of 0 throws away), 1 reads both.
uniform sampler2D u_colour_a;
uniform sampler2D u_colour_b;
uniform sampler2D u_depth_a;  // R32F mm, nearest
uniform sampler2D u_depth_b;
uniform float u_weight;

in vec2 g_uv_a;
in vec2 g_uv_b;
flat in float g_near;
out vec4 f_color;

void main() {
    float depth = texture(u_depth_a, g_uv_a).r;
#if BLEND
    float other = texture(u_depth_b, g_uv_b).r;
    depth = (depth <= 0.0 || other <= 0.0) ? 0.0 : mix(depth, other, u_weight);
#endif
    if (g_near > 0.0 && depth > g_near) discard;
    vec3 colour = texture(u_colour_a, g_uv_a).rgb;
#if BLEND
    colour = mix(colour, texture(u_colour_b, g_uv_b).rgb, u_weight);
#endif
    f_color = vec4(colour, 1.0);
}
