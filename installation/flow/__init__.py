"""Flow-based video synthesis (Bhat, Seitz, Hodgins, Khosla, SIGGRAPH 2004), as flow maps.

Water and smoke never repeat, so a frame-jumping texture cuts at every jump; here the picture
streams along flow lines instead, for as long as asked. ``field`` finds where and how a clip
streams (DIS), ``lines`` reads and writes flow lines (LINES.json) and turns them into a dense
field, ``synthesis`` plans a region and its two-phase clock, ``region`` plays it on the GPU
(``render.flow_advect``) one tick at a time, ``measure`` checks the result against the input.
"""
