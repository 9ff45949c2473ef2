"""Seamless per-pixel video loops (Liao, Joshi and Hoppe, SIGGRAPH 2013).

A whole-frame jump is seen wherever two independent things move with different periods; here
each pixel repeats its own period p_x from its own start s_x instead, the (p, s) labels chosen
by a multi-label graph cut of Liao 2013's consistency energy. Pure numpy, scipy and OpenCV: no
device, GL or file I/O (the command reads and writes)."""
