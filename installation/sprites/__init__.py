"""Video sprites: a subject filmed moving over a still background becomes a character that a
controller steers (matte, sprites, centroid-aligned distances, direction tables, player, pond).
Pure numpy and OpenCV: no GL, device or file I/O."""
