"""Regions of the picture that loop independently, each with its own texture.

``region`` is the value (an id and a mask); ``detect`` finds regions from motion; ``mask_files``
reads the masks a config gives (PNG files, polygons); ``textures`` analyses each region on its
own pixels and picks the background.
"""
