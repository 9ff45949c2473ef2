"""systemd's service watchdog: the main loop says it is alive, so a hung picture gets restarted.

The supervised parts have heartbeats; the drawing loop itself (GL calls, the output) is the one
thing a thread of the runtime cannot watch, because a hung driver call never returns. Under
``Type=notify`` with ``WatchdogSec=``, systemd sets ``$NOTIFY_SOCKET`` and ``$WATCHDOG_USEC`` and
kills and restarts the service when ``WATCHDOG=1`` stops coming. The protocol is one datagram on
a Unix socket (see sd_notify(3)), written here with the standard library: no libsystemd binding.
Without ``$NOTIFY_SOCKET`` (a terminal, the tests, another init) every call does nothing.
"""
from __future__ import annotations

import logging
import os
import socket

log = logging.getLogger(__name__)


class SystemdNotifier:
    """``ready()`` once playing, ``alive()`` from the main loop, ``stopping()`` on the way out."""

    def __init__(self, environ: dict[str, str] | None = None):
        env = os.environ if environ is None else environ
        address = env.get("NOTIFY_SOCKET", "")
        if address.startswith("@"):  # an abstract socket
            address = "\0" + address[1:]
        self._address = address or None
        usec = env.get("WATCHDOG_USEC", "")
        self.interval = int(usec) / 2e6 if usec.isdigit() and int(usec) > 0 else None
        self._socket = None
        if self._address:
            self._socket = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)

    @property
    def enabled(self) -> bool:
        return self._socket is not None

    def ready(self) -> None:
        self._send("READY=1")

    def alive(self) -> None:
        self._send("WATCHDOG=1")

    def status(self, text: str) -> None:
        """A one-line status that `systemctl status` shows."""
        self._send("STATUS=" + text.replace("\n", " "))

    def stopping(self) -> None:
        self._send("STOPPING=1")

    def close(self) -> None:
        if self._socket is not None:
            self._socket.close()
            self._socket = None

    def _send(self, message: str) -> None:
        if self._socket is None:
            return
        try:
            self._socket.sendto(message.encode(), self._address)
        except OSError as exc:  # systemd gone or restarting: the picture matters more
            log.warning("sd_notify %s failed: %s", message.split("=")[0], exc)
