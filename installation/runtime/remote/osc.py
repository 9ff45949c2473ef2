"""OSC in and out, so the rest of a show (lights, sound, other screens) can follow and steer it.

In (``[osc] listen``, UDP): ``/vt/stick X Y`` (-1..1 each, the controller stick's convention:
x right, y down) and ``/vt/trigger V`` (0..1) and ``/vt/range K`` (0..zones-1) steer as the
controller would and take over from it while they keep arriving (:data:`TAKEOVER_SECONDS`);
``/vt/next``, ``/vt/record`` and ``/vt/attract 0|1`` are actions, queued for the main loop like
the page's. ``/vt/beat`` (no arguments) marks a beat of the music, heard now
(:mod:`installation.runtime.parts.beats`). A datagram that is not OSC (or that pythonosc cannot take
apart: a bundle nested thousands deep), an unknown address or bad arguments are counted
(``malformed``, ``unknown``) and otherwise ignored, each kind logged at most once a minute; senders
other than loopback and ``allow`` are ``refused``; past :data:`MAX_RATE` messages a second the rest
are ``dropped``, so a flood costs the reader thread, never the picture. The reader is a supervised
part (``osc``): it beats at least every :data:`READ_TIMEOUT` seconds, and the supervisor restarts it
if it ever dies or hangs, as it does the camera; the page shows it with the other parts.

Out (``[osc] send``): ``/vt/clip NAME`` when a clip starts playing, ``/vt/jump REGION FROM TO``
on every jump of every region's player (so sound can follow the picture), ``/vt/recording 0|1``
and ``/vt/visitor 0|1`` as they change. Datagrams leave from a sender thread through a bounded
queue: the main loop only appends.
"""
from __future__ import annotations

import ipaddress
import logging
import queue
import socket
import threading
import time

from pythonosc import osc_packet
from pythonosc.osc_message_builder import OscMessageBuilder

from installation.controllers import Steering
from installation.errors import UserError
from installation.runtime.config import parse_listen, toml_value
from installation.runtime.parts.supervisor import Part

log = logging.getLogger(__name__)

TAKEOVER_SECONDS = 0.5  # OSC steering holds this long after its last message
MAX_RATE = 500.0  # messages a second the reader takes (a burst of BURST is fine)
BURST = 200
SEND_QUEUE = 256  # datagrams waiting for the sender thread; more are dropped and counted
NUMBER = (int, float)
READ_TIMEOUT = 0.2  # the reader's longest wait for a datagram, so it beats and sees stop()
SAY_EVERY = 60.0  # seconds between two log lines about the same kind of bad packet


def _number(value: object, lo: float, hi: float) -> float | None:
    if isinstance(value, bool) or not isinstance(value, NUMBER) or not lo <= value <= hi:
        return None
    return float(value)


class OscInput(Part):
    """The reader thread (a supervised part): parses, checks and turns messages into steering
    and actions. ``clock`` times the takeover and the rate; the heartbeat is the supervisor's
    monotonic time. ``start=False`` leaves starting the thread to a supervisor."""

    name = "osc"

    def __init__(self, listen: str, allow: list[str], board, zones: int,
                 clock=time.monotonic, start: bool = True):
        super().__init__()
        host, port = parse_listen(listen)
        self.board, self.zones, self._now = board, zones, clock
        self.allow = {ipaddress.ip_address(a) for a in allow}
        self.counts = dict.fromkeys(("received", "malformed", "unknown", "refused", "dropped"), 0)
        self._stick: tuple[float, float] | None = None
        self._range: int | None = None
        self._trigger = 0.0
        self._last = -1e9
        self._tokens, self._filled = float(BURST), clock()
        self._said: dict[str, float] = {}  # kind of bad packet -> when it was last logged
        self._said_refused: dict[str, float] = {}  # refused action and why -> when logged
        try:
            family = socket.AF_INET6 if ":" in host else socket.AF_INET
            self.sock = socket.socket(family, socket.SOCK_DGRAM)
            self.sock.bind((host, port))
        except OSError as exc:
            raise UserError(f"osc.listen = {toml_value(listen)}: cannot listen there "
                            f"({exc.strerror or exc}); pick a free port on an address of this "
                            "machine") from None
        self.sock.settimeout(READ_TIMEOUT)
        self._handlers = {"/vt/stick": self._on_stick, "/vt/trigger": self._on_trigger,
                          "/vt/range": self._on_range, "/vt/next": self._on_next,
                          "/vt/record": self._on_record, "/vt/attract": self._on_attract,
                          "/vt/beat": self._on_beat}
        self.on_beat = None  # called with the time (on ``clock``) of each /vt/beat
        self.board.set_info(osc=dict(self.counts))  # the page shows OSC is on, nothing yet
        if start:
            self.start()
        log.info("OSC in on %s:%d", *self.address)

    @property
    def address(self) -> tuple[str, int]:
        return self.sock.getsockname()[:2]

    def close(self) -> None:
        self.paused = True  # closed on purpose: a supervisor still checking leaves it
        self.stop()
        self.sock.close()

    # --- the reader thread ---------------------------------------------------------------------
    def step(self) -> bool:
        """One datagram, or none within :data:`READ_TIMEOUT`; a socket error ends the thread
        (the supervisor restarts it). Whatever a datagram holds, it is counted, never fatal."""
        try:
            data, sender = self.sock.recvfrom(65536)
        except (TimeoutError, socket.timeout):
            return True  # the wait was the idle time
        try:
            self._packet(data, sender[0])
        except Exception as exc:  # noqa: BLE001 - a bug in a handler: drop it, keep reading
            self._bad("malformed", "a datagram that could not be handled", sender[0], exc)
        self.board.set_info(osc=dict(self.counts))
        return True

    def _bad(self, kind: str, what: str, host: str, exc: BaseException | None = None) -> None:
        """Count one bad datagram; say so in the log at most once a minute for each kind."""
        self.counts[kind] += 1
        now = time.monotonic()
        if now - self._said.get(what, -SAY_EVERY) >= SAY_EVERY:
            self._said[what] = now
            why = f" ({type(exc).__name__}: {str(exc)[:120]})" if exc is not None else ""
            log.warning("OSC: dropped %s from %s%s; more are counted on the status page "
                        "(osc.%s)", what, host, why, kind, extra={"part": self.name})

    def _allowed(self, host: str) -> bool:
        try:
            ip = ipaddress.ip_address(host.split("%", 1)[0])
        except ValueError:
            return False
        mapped = getattr(ip, "ipv4_mapped", None)
        ip = mapped or ip
        return ip.is_loopback or ip in self.allow

    def _take_token(self) -> bool:
        now = self._now()
        self._tokens = min(BURST, self._tokens + (now - self._filled) * MAX_RATE)
        self._filled = now
        if self._tokens < 1.0:
            return False
        self._tokens -= 1.0
        return True

    def _packet(self, data: bytes, host: str) -> None:
        if not self._allowed(host):
            self.counts["refused"] += 1
            return
        try:
            messages = [m.message for m in osc_packet.OscPacket(data).messages]
        except Exception as exc:  # noqa: BLE001 - ParseError; a deep bundle's RecursionError;
            # whatever else pythonosc trips on in bytes from the network
            what = ("a datagram that is not OSC" if isinstance(exc, osc_packet.ParseError)
                    else "an OSC datagram that cannot be parsed")
            self._bad("malformed", what, host, exc)
            return
        for message in messages:
            if not self._take_token():
                self.counts["dropped"] += 1
                continue
            self.counts["received"] += 1
            handler = self._handlers.get(message.address)
            if handler is None:
                self.counts["unknown"] += 1
            else:
                try:
                    handled = handler(list(message.params))
                except Exception as exc:  # noqa: BLE001 - counted and dropped, never fatal
                    self._bad("malformed", f"a {message.address} message that failed", host, exc)
                    continue
                if not handled:
                    self.counts["malformed"] += 1

    def _steered(self) -> None:
        self._last = self._now()

    def _on_stick(self, args: list) -> bool:
        xy = [_number(a, -1.0, 1.0) for a in args]
        if len(xy) != 2 or None in xy:
            return False
        self._stick, self._range = (xy[0], xy[1]), None
        self._steered()
        return True

    def _on_trigger(self, args: list) -> bool:
        v = _number(args[0], 0.0, 1.0) if len(args) == 1 else None
        if v is None:
            return False
        self._trigger = v
        self._steered()
        return True

    def _on_range(self, args: list) -> bool:
        k = args[0] if len(args) == 1 else None
        if isinstance(k, bool) or not isinstance(k, int) or not 0 <= k < self.zones:
            return False
        self._range, self._stick = k, None
        self._steered()
        return True

    def _action(self, action: str, args: list, **kwargs: object) -> bool:
        if args:
            return False
        future = self.board.controls.submit(action, **kwargs)
        future.add_done_callback(lambda done: self._refused(action, done))
        return True

    def _refused(self, action: str, future) -> None:
        """Say why the loop refused an action (no other clip is ready, a recording runs): one
        line per action and reason at most every :data:`SAY_EVERY` seconds, so a sender
        repeating a refused ``/vt/next`` cannot flood the log (the loop's thread calls this)."""
        exc = future.exception()
        if exc is None:
            return
        key, now = f"{action}: {exc}", time.monotonic()
        if now - self._said_refused.get(key, -SAY_EVERY) >= SAY_EVERY:
            self._said_refused[key] = now
            log.info("OSC /vt/%s refused: %s", action, exc, extra={"part": self.name})

    def _on_next(self, args: list) -> bool:
        return self._action("next", args)

    def _on_record(self, args: list) -> bool:
        return self._action("record", args)

    def _on_attract(self, args: list) -> bool:
        if len(args) != 1 or args[0] not in (0, 1):  # True and False are 1 and 0 too
            return False
        return self._action("attract", [], on=bool(args[0]))

    def _on_beat(self, args: list) -> bool:
        if args:
            return False
        if self.on_beat is not None:
            self.on_beat(self._now())
        return True

    # --- the main loop's side ------------------------------------------------------------------
    def steer(self, steering: Steering) -> Steering:
        """``steering`` (the controller's), or OSC's while its messages keep arriving (the
        controller's button events still count)."""
        if self._now() - self._last > TAKEOVER_SECONDS:
            return steering
        stick, k = self._stick, self._range
        if k is not None:
            return Steering("range", (-1.0 + (2 * k + 1) / self.zones, 0.0), self._trigger,
                            steering.events)
        return Steering(steering.mode, stick, self._trigger, steering.events)


class OscOutput:
    """Sends to every ``send`` target from its own thread."""

    def __init__(self, targets: list[str]):
        self.targets = [_resolve(t) for t in targets]
        self.dropped = 0
        self._queue: queue.Queue = queue.Queue(SEND_QUEUE)
        self._sockets = {family: socket.socket(family, socket.SOCK_DGRAM)
                         for family in {f for f, _ in self.targets}}
        self._thread = threading.Thread(target=self._send_all, name="osc-out", daemon=True)
        self._thread.start()

    def send(self, address: str, *args: object) -> None:
        builder = OscMessageBuilder(address)
        for arg in args:
            builder.add_arg(arg)
        try:
            self._queue.put_nowait(builder.build().dgram)
        except queue.Full:
            self.dropped += 1

    def _send_all(self) -> None:
        while (dgram := self._queue.get()) is not None:
            for family, address in self.targets:
                try:
                    self._sockets[family].sendto(dgram, address)
                except OSError as exc:  # nobody listening yet, a network down: not our problem
                    log.debug("OSC to %s: %s", address, exc)

    def close(self) -> None:
        try:
            self._queue.put(None, timeout=1.0)
        except queue.Full:
            pass
        self._thread.join(timeout=5)
        for sock in self._sockets.values():
            sock.close()


def _resolve(target: str) -> tuple[int, tuple]:
    host, port = parse_listen(target)
    try:
        family, _, _, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0]
    except OSError as exc:
        raise UserError(f"osc.send: {toml_value(target)}: cannot find that host "
                        f"({exc.strerror or exc}); give an address or a name this machine "
                        "can resolve") from None
    return family, address


class OscLink:
    """The gallery's OSC: the input (or None) and the output (or None), and what the main loop
    reports each frame (the clip, the jumps, recording and visitor changes). The input's
    reader is one of :attr:`parts`, started by whoever supervises them (``start=True``: now)."""

    def __init__(self, section, board, zones: int, clock=time.monotonic, start: bool = True):
        self.input = (OscInput(section.listen, list(section.allow), board, zones, clock,
                               start=start)
                      if section.listen else None)
        try:
            self.output = OscOutput(list(section.send)) if section.send else None
        except BaseException:
            if self.input is not None:
                self.input.close()
            raise
        self._flags = {"/vt/recording": False, "/vt/visitor": False}

    @property
    def parts(self) -> list[Part]:
        """The supervised reader, if OSC listens."""
        return [self.input] if self.input is not None else []

    def steer(self, steering: Steering) -> Steering:
        return self.input.steer(steering) if self.input is not None else steering

    def clip(self, name: str) -> None:
        if self.output is not None:
            self.output.send("/vt/clip", name)

    def frame(self, show) -> None:
        """After a frame was stepped: one ``/vt/jump`` for each region whose player jumped."""
        if self.output is not None:
            for region, before, now in show.jumps:
                self.output.send("/vt/jump", region, before, now)

    def flags(self, recording: bool, visitor: bool) -> None:
        for address, on in (("/vt/recording", recording), ("/vt/visitor", visitor)):
            if on != self._flags[address]:
                self._flags[address] = on
                if self.output is not None:
                    self.output.send(address, int(on))

    def close(self) -> None:
        if self.input is not None:
            self.input.close()
        if self.output is not None:
            self.output.close()

    def __enter__(self) -> "OscLink":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
