"""SIGTERM (systemd's stop) and SIGINT (Ctrl-C) end the gallery gently: the loop finishes the
clip being written and its frame, then exits, instead of dying with a half-written file."""
from __future__ import annotations

import logging
import signal
import threading

log = logging.getLogger(__name__)


def stop_on_signals(stop: threading.Event) -> None:
    """SIGTERM and SIGINT set ``stop``. Only the main thread may install handlers: a gallery
    run from another thread (the tests) leaves them as they are."""
    if threading.current_thread() is not threading.main_thread():
        return

    def handler(signum, frame):
        log.info("signal %d: finishing the clip being written, then exiting", signum)
        stop.set()

    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)
