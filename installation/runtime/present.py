"""What one output frame of the gallery shows, once its tick has drawn the texture's layers.

The picture is the 3D portrait's where the config has one (else the flat renderer's), with the
motion figure and the sprites over it while the gallery is open (closed: the picture alone).
A leader sends the frame to its followers before its output shows it and logs it once shown;
the preview is offered what the output showed (after the soft edges, where a blend is set).
"""
from __future__ import annotations


def present(gallery) -> None:
    """Compose, send and show the frame ``gallery``'s tick just drew."""
    g, p = gallery, gallery.parts
    picture = p.portrait.picture(g._last_drawn if g._open else [], g.show, g.fade)
    if g._open:
        picture = g.figure.frame(picture, move=not g.paused)
        picture = g.pond.frame(picture, g.stick, g.show, g.show_clip, move=not g.paused)
    if p.sync is not None:  # the followers show it when this output does
        p.sync.frame(g.frames_drawn, g._last_drawn, p.renderer, g.show, g.stick, p.output,
                     g.flows)
    p.output.write(picture)
    if p.sync is not None:
        p.sync.presented()
    p.preview.offer(p.output.shown(picture))
