"""What the gallery loop tells the status board and systemd once a second: the state, the
clip, fps and drops, the library's totals, every device and part."""
from __future__ import annotations


def report(g, output, now: float) -> None:
    """``g``: the running :class:`installation.runtime.gallery.Gallery`."""
    b = g.board
    state = ("closed" if not g._open else
             "visitor" if g._visitor_active(now) else "attract")
    b.set_info(ready=g.catalog.ready_names())
    b.update(frames_rendered=g.frames_drawn,
             fps=g._rate.update(now, g.frames_drawn),
             dropped_frames=getattr(output, "dropped", 0),
             clip=g.show.clip_id if g.show else None,
             regions=(g.show.region_ids or [0]) if g.show else [],
             open=g._open,
             state=state,
             clips_recorded=g.camera.clips_recorded)
    totals = g.catalog.library_totals
    if totals is not None:  # the catalog's last scan (every few seconds), not a walk now
        b.update(library_clips=totals[0], library_bytes=totals[1])
    g.notifier.status(f"{state}: {g.show.clip_id if g.show else '-'}, "
                         f"{g.frames_drawn} frames")
    b.set_device("camera", "disconnected" if not g.camera.connected else
                 "stalled" if g.camera.stalled else "ok",
                 g.cfg.camera.source)
    b.set_device("store", "disk full" if g.camera.disk_full else "ok",
                 g.library.root)
    b.set_device("controller", "ok" if g.controller.connected else "disconnected",
                 g.cfg.controller.device)
    b.set_device("display", "ok", g.cfg.display.output)
    for part in (g.camera, g.catalog, g.live_part):
        b.set_part(part.name, "running" if part.alive else
                   "paused" if part.paused else "failed")
    b.set_part("playback", "running")  # this loop; a hung one is systemd's watchdog's job
    b.set_part("input", "running")
