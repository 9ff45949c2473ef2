"""The supervised parts: each long-running job (the camera, the catalog's analyses, a
visitor clip's live analysis, the sprites, the portraits' mattes, the flow layers,
MIDI and the beats) is a thread with a heartbeat that :mod:`.supervisor` restarts
when it dies or is stuck; and what the gallery's drawing asks of them."""
