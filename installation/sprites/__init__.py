"""Video sprites: a subject filmed moving over a still background becomes a character that a
controller steers: matte, sprites, centroid-aligned distances, direction tables, player, walls,
the pond. Pure numpy and OpenCV (no device or file I/O); the one call that meets GL is
``Pond.draw``, through the renderer it is given."""
