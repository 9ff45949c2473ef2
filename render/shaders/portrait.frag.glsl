#version 330
// The portrait's colour: frame a and frame b at the vertex's colour positions, crossfaded.
// On a torn triangle (g_near > 0) a pixel whose own depth is far is not the body's: it is left
// to the layer behind. An unmeasured one is kept: stereo's holes at an edge take in the body's
// outermost pixels, and a cell's worth of the wall moving with the body is the lesser fault.
// With a matte (u_matted) the front layer is the subject alone and its alpha is the matte's,
// read between pixels: the outline is the colour matte's, anti-aliased, whatever the mesh step.
// PLATE 1 draws the back layer of a matted portrait: the background plate, which shows the
// live picture where its alpha is 0 and itself elsewhere; past the picture's edges (colour
// positions outside 0..1) both are read mirrored, so the wall's texture goes on.
// BLEND is defined by the renderer: 0 reads frame a only (llvmpipe pays for every texture read
// a frame, even one a uniform weight of 0 throws away), 1 reads both.
uniform sampler2D u_colour_a;
uniform sampler2D u_colour_b;
uniform sampler2D u_depth_a;  // R32F mm, nearest
uniform sampler2D u_depth_b;
uniform sampler2D u_matte_a;  // R8 alpha, 1 = subject
uniform sampler2D u_matte_b;
uniform sampler2D u_plate_a;  // RGBA: the plate, alpha 1 where it stands in for the picture
uniform sampler2D u_plate_b;
uniform float u_weight;
uniform bool u_matted;

in vec2 g_uv_a;
in vec2 g_uv_b;
flat in float g_near;
out vec4 f_color;

#if PLATE
vec3 plate(sampler2D plate, sampler2D live, vec2 uv) {
    uv = 1.0 - abs(1.0 - mod(abs(uv), 2.0));  // mirrored past the edges
    vec4 p = texture(plate, uv);
    return mix(texture(live, uv).rgb, p.rgb, p.a);
}

void main() {
    vec3 colour = plate(u_plate_a, u_colour_a, g_uv_a);
#if BLEND
    colour = mix(colour, plate(u_plate_b, u_colour_b, g_uv_b), u_weight);
#endif
    f_color = vec4(colour, 1.0);
}
#else
void main() {
    float depth = texture(u_depth_a, g_uv_a).r;
#if BLEND
    float other = texture(u_depth_b, g_uv_b).r;
    depth = (depth <= 0.0 || other <= 0.0) ? 0.0 : mix(depth, other, u_weight);
#endif
    if (g_near > 0.0 && depth > g_near) discard;
    float alpha = 1.0;
    if (u_matted) {
        alpha = texture(u_matte_a, g_uv_a).r;
#if BLEND
        alpha = mix(alpha, texture(u_matte_b, g_uv_b).r, u_weight);
#endif
        if (alpha < 0.5 / 255.0) discard;
    }
    vec3 colour = texture(u_colour_a, g_uv_a).rgb;
#if BLEND
    colour = mix(colour, texture(u_colour_b, g_uv_b).rgb, u_weight);
#endif
    f_color = vec4(colour, alpha);
}
#endif
