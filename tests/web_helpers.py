"""Helpers for the technician's page tests: HTTP calls with or without the token, a library
seeded with fixture clips, the real gallery running headless on a replayed camera in a thread,
and an OSC receiver that records what arrives."""
from __future__ import annotations

import json
import socket
import threading
import urllib.error
import urllib.request
from pathlib import Path

from capture import ClipLibrary, Recorder, load_clip
from helpers import next_millisecond, wait_for
from installation.runtime.gallery import Gallery
from installation.runtime.remote.board import StatusBoard
from installation.runtime.remote.web_server import StatusServer
from runtime_helpers import gallery_config

TOKEN = "0123456789abcdef-token"


def call(url: str, method: str = "GET", body: object = None, token: str | None = None,
         raw: bytes | None = None, headers: dict[str, str] | None = None
         ) -> tuple[int, dict[str, str], bytes]:
    """(status, headers, body) of one request; 4xx and 5xx are answers, not exceptions."""
    headers = dict(headers or {})
    if token:
        headers["Authorization"] = f"Bearer {token}"
    data = raw if raw is not None else (json.dumps(body).encode() if body is not None else None)
    if data is not None:
        headers["Content-Type"] = "application/json"
    request = urllib.request.Request(url, data=data, method=method, headers=headers)
    try:
        with urllib.request.urlopen(request, timeout=20) as answer:
            return answer.status, dict(answer.headers), answer.read()
    except urllib.error.HTTPError as exc:
        return exc.code, dict(exc.headers), exc.read()


def call_json(url: str, method: str = "GET", body: object = None,
              token: str | None = None) -> tuple[int, dict]:
    code, _, data = call(url, method, body, token)
    return code, json.loads(data)


def seed_library(root: Path, clips: dict[str, Path]) -> ClipLibrary:
    """A library holding each fixture clip under its name (the name may be markup)."""
    lib = ClipLibrary(str(root))
    for name, path in clips.items():
        frames = load_clip(str(path)).frames
        rec = Recorder(lib).start(name, fps=30.0, size=(frames.shape[2], frames.shape[1]),
                                  source=f"fixture {path.name}")
        for f in frames:
            rec.write(f)
        rec.finish()
        next_millisecond()  # distinct creation times: a stable library order
    return lib


class OscReceiver:
    """A UDP socket on loopback collecting OSC messages as (address, args)."""

    def __init__(self):
        from pythonosc import osc_packet
        self._parse = osc_packet.OscPacket
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.messages: list[tuple[str, list]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    @property
    def target(self) -> str:
        return "127.0.0.1:%d" % self.sock.getsockname()[1]

    def _read(self) -> None:
        while not self._stop.is_set():
            try:
                data, _ = self.sock.recvfrom(65536)
            except socket.timeout:
                continue
            for m in self._parse(data).messages:
                self.messages.append((m.message.address, list(m.message.params)))

    def of(self, address: str) -> list[list]:
        return [args for a, args in list(self.messages) if a == address]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.sock.close()


class RunningGallery:
    """The real gallery on a replayed camera, headless, on a thread, its status server on
    ``listen`` (off loopback with the token) and OSC in and out; ``stop()`` ends it."""

    def __init__(self, tmp: Path, camera: Path, library: dict[str, Path], osc_send: str,
                 listen: str = "0.0.0.0:0", token: str | None = TOKEN):
        seed_library(tmp / "library", library)
        status = f'listen = "{listen}"' + (f'\ntoken = "{token}"' if token else "")
        self.cfg = gallery_config(
            tmp, f"replay:{camera}", status=status,
            recording='seconds = 2\ntrigger = "button"\ncooldown_seconds = 600',
            attract="clip_seconds = 600\ncrossfade_seconds = 0.2\nidle_seconds = 1",
            osc=f'listen = "127.0.0.1:0"\nsend = ["{osc_send}"]')
        self.board = StatusBoard()
        self.server = StatusServer(self.board, self.cfg.status.listen, self.cfg.status.token)
        self.url = "http://127.0.0.1:%d" % self.server.address[1]
        self.token = token
        self.frames: list[tuple[str | None, tuple[int, ...]]] = []  # each tick's player frames
        self.gallery = Gallery(self.cfg, board=self.board, on_frame=self._record_frame)
        self.failure: BaseException | None = None
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _record_frame(self, gallery) -> None:
        show = gallery.show
        self.frames.append((show.clip_id, tuple(t.player.frame for t in show.tracks))
                           if show else (None, ()))

    def _run(self) -> None:
        try:
            self.gallery.run()
        except BaseException as exc:  # noqa: BLE001 - reported by the tests
            self.failure = exc

    def status(self) -> dict:
        return call_json(self.url + "/status", token=self.token)[1]

    def osc_address(self) -> tuple[str, int]:
        return wait_for(lambda: self.gallery.parts and self.gallery.parts.osc.input.address,
                        what="the OSC input")

    def stop(self) -> None:
        self.gallery.stop_requested.set()
        self._thread.join(timeout=60)
        self.server.close()
        if self.failure is not None:
            raise self.failure
