#version 330
// Flow maps, blending: four phases with staggered restarts, each its source picture read
// through its map, weighted by u_weight (sums to 1; a phase restarts at weight 0, so it never
// pops). A plain mix of unrelated textures loses contrast (at equal weights of two their detail
// falls to 1/sqrt(2)), so the detail (a source minus its local mean: u_mean*, 8 x 8 box means
// read linearly) is mixed with weights renormalised to unit energy; the local means mix
// linearly, and their mix's departure from the flowing area's mean colour (u_level) is scaled
// by u_spread (installation/flow/mixing.py, spread_scale), which gives it back the variance
// one phase has: a plain mix of four even phases of smoke kept 0.66 of its puffs' contrast.
// Outside the flowing area (u_mask) the clip's still background shows.
//
// A bilinear read at sub-pixel fraction t keeps 1 - 2 t (1 - t) (1 - cos w) of a frequency's
// energy per axis: nothing at t = 0 (a fresh map), most at t = 1/2. A source's alpha holds its
// luma's sharpening delta (0.5 = none), calibrated for the average fraction (1/6 of t (1 - t)
// per axis, see installation/flow/phases.py); it is added scaled by the fraction's own
// t (1 - t) against that average, so no fraction is left soft or over-sharpened.
//
// A phase's detail drifts with its age (its map shears and squeezes the source where the field
// is not the clip's own motion, and reads more of the padding): u_gain scales each phase's
// detail by the gain measured on the clip for its age (installation/flow/phases.py,
// detail_gains), times the frame's mix scale (an even mix of sparse detail reads sharper than
// its phases: installation/flow/mixing.py), so the blend holds the input's detail whatever the
// phases' ages.
//
// Source pictures are the phase's clip frame padded by u_margin pixels on every side, the
// padding filled with water that flows in from upstream (installation/flow/phases.py), so a
// map that has travelled upstream out of the flowing area (or out of the picture) reads water.
//
// A GL may filter an 8-bit texture to 8 bits: llvmpipe rounds every linear read of one to a
// whole grey level (half up), noise that is structured at fractions of 1/4 and 1/2 and had a
// phase read there with 4-7% more Laplacian contrast than the same read done exactly. So a
// source is read texel by texel and weighed in float (the GL rule for linear reads clamped to
// the edge), and the box means are float textures, which are filtered in float.
uniform sampler2D u_maps0;
uniform sampler2D u_maps1;
uniform sampler2D u_source[4];
uniform sampler2D u_mean[4];      // the sources' box means (RGBA32F), over the same padded picture
uniform sampler2D u_mask;         // R8, 1 where the picture flows
uniform sampler2D u_background;   // RGBA8
uniform vec2 u_size;
uniform float u_margin;
uniform vec4 u_weight;
uniform vec3 u_level;             // the flowing area's mean colour in the still background
uniform float u_spread;            // the local means' mix scale around u_level
uniform vec4 u_gain;              // each phase's detail gain: at its age, times the mix scale

out vec4 f_color;

// The linear read of ``source`` (``padded`` pixels) at ``at`` (pixels, centres at +0.5), in
// float; ``t`` its sub-pixel fraction.
vec4 linear_read(sampler2D source, vec2 at, vec2 padded, out vec2 t) {
    vec2 corner = floor(at - 0.5);
    t = at - 0.5 - corner;
    ivec2 last = ivec2(padded) - 1;
    ivec2 i0 = clamp(ivec2(corner), ivec2(0), last), i1 = clamp(ivec2(corner) + 1, ivec2(0), last);
    vec4 top = mix(texelFetch(source, i0, 0), texelFetch(source, ivec2(i1.x, i0.y), 0), t.x);
    vec4 bottom = mix(texelFetch(source, ivec2(i0.x, i1.y), 0), texelFetch(source, i1, 0), t.x);
    return mix(top, bottom, t.y);
}

vec3 detail(sampler2D source, sampler2D mean, vec2 map, vec2 padded, out vec3 local) {
    vec2 t;
    vec4 texel = linear_read(source, map + u_margin, padded, t);
    local = texture(mean, (map + u_margin) / padded).rgb;
    float fraction = 3.0 * (t.x * (1.0 - t.x) + t.y * (1.0 - t.y));  // 1 on average
    return texel.rgb + fraction * (texel.a - 128.0 / 255.0) - local;
}

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 m0 = texelFetch(u_maps0, px, 0), m1 = texelFetch(u_maps1, px, 0);
    vec2 padded = u_size + 2.0 * u_margin;
    vec3 mean0, mean1, mean2, mean3;
    vec3 d0 = detail(u_source[0], u_mean[0], m0.xy, padded, mean0);
    vec3 d1 = detail(u_source[1], u_mean[1], m0.zw, padded, mean1);
    vec3 d2 = detail(u_source[2], u_mean[2], m1.xy, padded, mean2);
    vec3 d3 = detail(u_source[3], u_mean[3], m1.zw, padded, mean3);
    vec4 w = u_weight;
    vec3 mean = u_level + u_spread * (w.x * mean0 + w.y * mean1 + w.z * mean2 + w.w * mean3
                                      - u_level);
    vec4 g = w * u_gain;
    vec3 sharp = (g.x * d0 + g.y * d1 + g.z * d2 + g.w * d3) / length(w);
    float mask = texelFetch(u_mask, px, 0).r;
    vec3 still = texelFetch(u_background, px, 0).rgb;
    f_color = vec4(mix(still, clamp(mean + sharp, 0.0, 1.0), mask), 1.0);
}
