#version 330
// Benchmark floor (benchmarks/flow.py): the texture reads of flow_advect.frag.glsl (PASS 0)
// and flow_blend.frag.glsl (PASS 1) where identity maps read, drawn through the same
// pipeline, with nothing computed beyond adding what was read: what the flow costs above its
// memory traffic.
uniform sampler2D u_maps;
uniform sampler2D u_field;
uniform sampler2D u_source0;
uniform sampler2D u_source1;
uniform sampler2D u_mask;
uniform sampler2D u_background;
uniform sampler2D u_mean0;
uniform sampler2D u_mean1;
uniform vec2 u_size;
uniform float u_margin;

out vec4 f_color;

void main() {
    vec2 uv = gl_FragCoord.xy / u_size;
    ivec2 px = ivec2(gl_FragCoord.xy);
#if PASS == 0
    f_color = texture(u_maps, uv) + texture(u_field, uv).xyxy;
#else
    vec4 map = texelFetch(u_maps, px, 0);
    vec2 at = (gl_FragCoord.xy + u_margin) / (u_size + 2.0 * u_margin);  // identity maps' reads
    vec3 sum = map.rgb + texture(u_source0, at).rgb + texture(u_source1, at).rgb
             + texture(u_mean0, at).rgb + texture(u_mean1, at).rgb
             + texelFetch(u_mask, px, 0).r + texelFetch(u_background, px, 0).rgb;
    f_color = vec4(sum, 1.0);
#endif
}
