"""Motion Graphs (Kovar, Gleicher, Pighin 2002): the video textures' idea on motion capture.

``bvh`` reads and writes BVH and runs forward kinematics; ``window_distance`` is the
point-cloud distance between windows of frames, all pairs at once; ``graph`` finds and blends
transitions and keeps the largest strongly connected component; ``synthesis`` walks it (random
walks, path fitting, steering) and builds the output motion.
"""
