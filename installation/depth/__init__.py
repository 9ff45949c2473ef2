"""Depth: what a camera that measures distance adds to a clip.

``box`` finds the near-far box the subject stands in (the nearest coherent body in the depth
histogram, or a range a person gives); ``matte`` cuts the subject out of every frame by depth,
with the holes where stereo fails decided by colour and the result steadied over time;
``composite`` makes the depth of a picture the renderer composites from regions; ``orbit`` turns
a controller's stick into the view angles of the 3D portrait. Pure numpy and OpenCV: no
GL, no files (frames come in as arrays).
"""
