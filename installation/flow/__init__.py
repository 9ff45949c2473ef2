"""Flow-based video synthesis (Bhat, Seitz, Hodgins, Khosla, SIGGRAPH 2004), as flow maps.

Water and smoke never repeat, so a frame-jumping texture cuts at every jump; here the picture
streams along flow lines instead, for as long as asked. ``field`` finds where and how a clip
streams (DIS), ``lines`` reads LINES.json, turns lines into a dense field and traces lines in a
field, ``plan`` puts them together for a clip, ``phases`` holds the plan and the two-phase
clock (pure numpy), ``playback`` plays a plan on the GPU (``render.flow_advect``) one tick at a
time, as a gallery region or for the offline command, and ``measure`` checks the result
against the input.
"""
