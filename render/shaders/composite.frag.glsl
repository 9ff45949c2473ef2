#version 330
// Pass 1, one region at source resolution: frame a, or a and b blended by u_weight, or a and b
// warped toward each other along the optical flow (morph). The output is premultiplied by the
// region's mask: blending (ONE, ONE_MINUS_SRC_ALPHA) lays the region over the regions drawn
// before it, and where nothing lies below (or the mask is 1) it is written without blending.
//
// MODE and OPAQUE are defined by the renderer that compiles this file: MODE 0 cut (a only),
// 1 crossfade, 2 morph; OPAQUE 1 for tiles where the mask is 1 throughout, which skips the mask
// read (the layer's u_opacity still applies; below 1 the renderer blends those tiles too).
// One program per variant, because llvmpipe runs both sides of a branch, even a uniform one,
// and each texture read costs about 4 ms a 1080p frame there.
//
// Texture row 0 is the image's top row (frames are uploaded straight from numpy), and so is
// framebuffer row 0 here: pixel (x, y) of the image is gl_FragCoord (x + 0.5, y + 0.5).
uniform sampler2DArray u_frames;   // RGBA8 frame cache
uniform sampler2DArray u_masks;    // R8 region masks
uniform sampler2D u_flow;          // RG32F flow a -> b, in uv units (morph only)
uniform vec2 u_size;               // source size in pixels
uniform int u_mask;
uniform int u_layer_a;
uniform int u_layer_b;
uniform float u_weight;            // 0 shows a, 1 shows b
uniform float u_opacity;           // scales the mask (1: the region as its mask says)

out vec4 f_color;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
#if OPAQUE
    float mask = u_opacity;
#else
    float mask = texelFetch(u_masks, ivec3(px, u_mask), 0).r * u_opacity;
#endif
    vec3 color;
#if MODE == 2
    // Flow f maps a pixel of a to where it is in b: a(x) ~ b(x + f). At time w a point of a
    // has moved by w * f, a point of b has (1 - w) * f still to go.
    vec2 uv = gl_FragCoord.xy / u_size;
    vec2 f = texture(u_flow, uv).xy;
    vec3 a = texture(u_frames, vec3(uv - u_weight * f, u_layer_a)).rgb;
    vec3 b = texture(u_frames, vec3(uv + (1.0 - u_weight) * f, u_layer_b)).rgb;
    color = mix(a, b, u_weight);
#elif MODE == 1
    color = mix(texelFetch(u_frames, ivec3(px, u_layer_a), 0).rgb,
                texelFetch(u_frames, ivec3(px, u_layer_b), 0).rgb, u_weight);
#else
    color = texelFetch(u_frames, ivec3(px, u_layer_a), 0).rgb;
#endif
    f_color = vec4(color * mask, mask);
}
