#version 330
// Flow maps, advection: each pixel's source positions are carried one frame along the field.
// u_maps0 and u_maps1 hold, for each output pixel, where in its phase's source picture it
// reads (phases 0 and 1 in u_maps0's xy and zw, phases 2 and 3 in u_maps1's; pixel units with
// pixel centres at +0.5). One semi-Lagrangian step: map'(x) = map(x - v(x)): the texture
// streams downstream while the map stays smooth, so repeating the step never blurs the picture
// (only the source is read, once, per frame). v is the field times u_control (the controller's
// rotation and speed). A phase restarting (u_restart) gets the identity map: its new source
// shows undistorted. Only the flowing area's bounding box u_box (x0, y0, x1, y1 of pixel
// centres) is drawn and kept; a trace that leaves it continues straight:
// map(y) = map(clamp(y)) + (y - clamp(y)), no branch (llvmpipe pays for both sides of one).
uniform sampler2D u_maps0;    // RGBA32F, the picture's size
uniform sampler2D u_maps1;
uniform sampler2D u_field;    // RG32F, pixels a frame, any grid over the picture
uniform vec2 u_size;          // picture size in pixels
uniform vec4 u_box;
uniform mat2 u_control;
uniform vec4 u_restart;       // 1 where a phase starts again

layout(location = 0) out vec4 f_map0;
layout(location = 1) out vec4 f_map1;

void main() {
    vec2 x = gl_FragCoord.xy;
    vec2 v = u_control * texture(u_field, x / u_size).xy;
    vec2 y = x - v;
    vec2 inside = clamp(y, u_box.xy, u_box.zw);
    vec4 beyond = (y - inside).xyxy;
    f_map0 = mix(texture(u_maps0, inside / u_size) + beyond, x.xyxy, u_restart.xxyy);
    f_map1 = mix(texture(u_maps1, inside / u_size) + beyond, x.xyxy, u_restart.zzww);
}
