#version 330
// Flow maps, blending: two phases half a period apart, each its source picture read through
// its map, weighted by a triangle (u_weight sums to 1; a phase restarts at weight 0, so it
// never pops). A plain mix of two unrelated textures loses contrast (at equal weights their
// detail falls to 1/sqrt(2)), so the detail (a source minus its local mean: u_mean*, its
// 8 x 8 box means, read linearly) is mixed with weights renormalised to unit energy, and only
// the local means mix linearly: the blend keeps the input's high frequencies. Outside the
// flowing area (u_mask) the clip's still background shows.
//
// Source pictures are the phase's clip frame padded by u_margin pixels on every side with
// the flowing texture mirrored in, so a map that has travelled upstream out of the flowing
// area (or out of the picture) still reads water.
uniform sampler2D u_maps;
uniform sampler2D u_source0;
uniform sampler2D u_source1;
uniform sampler2D u_mask;         // R8, 1 where the picture flows
uniform sampler2D u_background;   // RGBA8
uniform sampler2D u_mean0;        // the sources' box means, over the same padded picture
uniform sampler2D u_mean1;
uniform vec2 u_size;
uniform float u_margin;
uniform vec2 u_weight;

out vec4 f_color;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 map = texelFetch(u_maps, px, 0);
    vec2 padded = u_size + 2.0 * u_margin;
    vec2 uv0 = (map.xy + u_margin) / padded;
    vec2 uv1 = (map.zw + u_margin) / padded;
    vec3 a = texture(u_source0, uv0).rgb;
    vec3 b = texture(u_source1, uv1).rgb;
    vec3 mean_a = texture(u_mean0, uv0).rgb;
    vec3 mean_b = texture(u_mean1, uv1).rgb;
    vec3 mean = u_weight.x * mean_a + u_weight.y * mean_b;
    vec3 detail = (u_weight.x * (a - mean_a) + u_weight.y * (b - mean_b)) / length(u_weight);
    float mask = texelFetch(u_mask, px, 0).r;
    vec3 still = texelFetch(u_background, px, 0).rgb;
    f_color = vec4(mix(still, clamp(mean + detail, 0.0, 1.0), mask), 1.0);
}
