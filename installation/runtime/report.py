"""What the gallery loop tells the status board and systemd once a second: the state, the
clip, fps and drops, the library's totals, every device and part."""
from __future__ import annotations


def report(g, now: float) -> None:
    """``g``: the running :class:`installation.runtime.gallery.Gallery`."""
    b, p = g.board, g.parts
    state = ("closed" if not g._open else
             "visitor" if g._visitor_active(now) else "attract")
    b.set_info(ready=p.catalog.ready_names(), rate_notes=p.catalog.rate_notes())
    b.update(frames_rendered=g.frames_drawn,
             fps=g._rate.update(now, g.frames_drawn),
             dropped_frames=getattr(p.output, "dropped", 0),
             clip=g.show.clip_id if g.show else None,
             regions=(g.show.region_ids or [0]) if g.show else [],
             open=g._open,
             state=state,
             clips_recorded=p.camera.clips_recorded)
    totals = p.catalog.library_totals
    if totals is not None:  # the catalog's last scan (every few seconds), not a walk now
        b.update(library_clips=totals[0], library_bytes=totals[1])
    g.notifier.status(f"{state}: {g.show.clip_id if g.show else '-'}, "
                         f"{g.frames_drawn} frames")
    b.set_device("camera", "disconnected" if not p.camera.connected else
                 "stalled" if p.camera.stalled else "ok",
                 g.cfg.camera.source)
    b.set_device("store", "disk full" if p.camera.disk_full else "ok",
                 p.library.root)
    b.set_device("controller", "ok" if p.controller.connected else "disconnected",
                 g.cfg.controller.device)
    b.set_device("display", "ok", g.cfg.display.output)
    for part in (p.camera, p.catalog, p.live_part, *p.osc.parts):
        b.set_part(part.name, "running" if part.alive else
                   "paused" if part.paused else "failed")
    b.set_part("playback", "running")  # this loop; a hung one is systemd's watchdog's job
    b.set_part("input", "running")
