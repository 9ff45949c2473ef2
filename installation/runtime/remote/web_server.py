"""The status server: aiohttp on its own event-loop thread, for the page, Prometheus and actions.

Why asynchronous: a page with a live preview, polling and actions keeps several connections
open; a thread per connection lets slow clients pile up threads, while one event loop serves
them all from one thread, and the picture's thread never waits on a client (it only writes to
the board). The bounds a server on a gallery's network needs:

* no client locks out another (the technician's phone beside a scanner or a stuck script): one
  address holds at most :data:`PER_CLIENT` connections (its next one is closed as soon as it is
  accepted), and with :data:`MAX_CONNECTIONS` open, a newcomer from an address holding fewer
  takes the place of the longest-waiting idle connection of the address holding the most (a
  connection inside a request is never closed for it);
* a request's head (its line and headers) must all arrive within :data:`HEAD_SECONDS` of the
  connection or of the previous answer (a client that sends nothing or drips bytes is cut off,
  so an idle connection holds its place briefly), a body within :data:`REQUEST_SECONDS`, and a
  body is at most :data:`MAX_BODY` bytes;
* with a token, every request but the page's empty shell carries ``Authorization: Bearer
  TOKEN`` (a header a page on another site cannot make the browser send; no cookie is ever
  accepted), else 401 - whatever bytes the header holds;
* a request the server cannot take (a bad request line or header, a handler's exception) is
  logged as one line, at most once a minute for each kind (:data:`SAY_EVERY`): a scanner on the
  gallery's network must not fill the journal with tracebacks.
"""
from __future__ import annotations

import asyncio
import hmac
import logging
import socket
import threading
import time
from collections import Counter

from aiohttp import web

from installation.errors import UserError
from installation.runtime.config import is_loopback, parse_listen, toml_value

log = logging.getLogger(__name__)

MAX_CONNECTIONS = 16  # served at once; more are closed at once (a browser and a scraper need 2)
REQUEST_SECONDS = 5.0  # for a whole request to arrive; a client dripping headers is cut off
MAX_BODY = 16 * 1024  # an action's JSON body is a few bytes
OPEN_PATHS = frozenset({"/", "/page.js", "/page.css"})  # the shell: no state, no action
SAY_EVERY = 60.0  # seconds between two log lines about the same kind of bad request
PER_CLIENT = 8  # connections one address may hold (a browser opens up to 6 to one server)
HEAD_SECONDS = 2.0  # for a request's head to arrive (one packet from any phone on the network)
CLOSE_SECONDS = 5.0  # for the server's thread to end at a close where the caller gives no bound
HANDLER_GRACE = 0.1  # for a request being answered at a close to finish before it is cancelled


class _OneLinePerKind(logging.Filter):
    """aiohttp's "Error handling request" records, as one line per kind of error (its type) at
    most every :data:`SAY_EVERY` seconds. A malformed request (aiohttp's HTTP errors) is a
    warning without a traceback; anything else is a bug and keeps its first traceback."""

    def __init__(self) -> None:
        super().__init__()
        self._said: dict[str, float] = {}

    def filter(self, record: logging.LogRecord) -> bool:
        from aiohttp.http_exceptions import HttpProcessingError
        exc = record.exc_info[1] if record.exc_info else None
        kind = type(exc).__name__ if exc is not None else record.getMessage()[:80]
        now = time.monotonic()
        if now - self._said.get(kind, -SAY_EVERY) < SAY_EVERY:
            return False
        self._said[kind] = now
        if exc is None or isinstance(exc, HttpProcessingError):
            text = "" if exc is None else str(getattr(exc, "message", "") or exc)
            what = (text.strip().splitlines() or [""])[0].rstrip(": ")[:160]
            said = record.getMessage()
            record.msg = "status: %s (%s%s); the same again within %.0f s is not logged"
            record.args = (said, kind, f": {what}" if what else "", SAY_EVERY)
            record.exc_info = record.exc_text = None
            if record.levelno > logging.WARNING:  # a client's mistake, not the installation's
                record.levelno, record.levelname = logging.WARNING, "WARNING"
        return True


def _request_logger() -> logging.Logger:
    """A logger of this server's own (not in the registry, so never kept after it), under this
    module's: its filter's memory of what was said lives and dies with the server."""
    logger = logging.Logger(f"{__name__}.requests")
    logger.parent = log
    logger.addFilter(_OneLinePerKind())
    return logger


class _Gate(asyncio.Protocol):
    """A connection just accepted, until its peer is known: ``admit(transport)`` answers the
    request handler that takes the transport over, or None (the connection is closed)."""

    def __init__(self, admit) -> None:
        self._admit = admit

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        handler = self._admit(transport)
        if handler is None:
            transport.close()
            return
        transport.set_protocol(handler)
        handler.connection_made(transport)


class StatusServer:
    """Serves ``board`` on ``listen`` ("host:port"; port 0 picks a free one, see ``address``)."""

    def __init__(self, board, listen: str = "127.0.0.1:8321", token: str | None = None):
        from installation.runtime.remote.web_routes import add_routes

        host, port = parse_listen(listen)
        if token is None and not is_loopback(host):
            raise UserError(f"the status endpoint on {listen} is reachable from other machines; "
                            "give it a token (status.token)")
        self.board, self.token = board, token
        # read now, from the module, so that a test can lower them
        self._max_connections, self._deadline = MAX_CONNECTIONS, REQUEST_SECONDS
        self._sock = _bind(host, port, listen)
        self._loop = asyncio.new_event_loop()
        self._timers: dict[object, asyncio.TimerHandle] = {}  # handler -> its head's deadline
        self._head = min(HEAD_SECONDS, self._deadline)
        self._clients: dict[object, tuple[str, asyncio.BaseTransport]] = {}  # handler -> peer
        self._said: dict[str, float] = {}
        app = web.Application(middlewares=[self._guard], client_max_size=MAX_BODY)
        add_routes(app, board, self._deadline)
        self._ready = threading.Event()
        self._failure: BaseException | None = None
        self._thread = threading.Thread(target=self._serve, args=(app,), name="status-server",
                                        daemon=True)
        self._thread.start()
        self._ready.wait()
        if self._failure is not None:
            raise self._failure
        log.info("status endpoint on %s", self.url, extra={"listen": self.url})

    # --- the loop's thread ---------------------------------------------------------------------
    def _serve(self, app: web.Application) -> None:
        asyncio.set_event_loop(self._loop)
        try:
            self._loop.run_until_complete(self._start(app))
        except BaseException as exc:  # noqa: BLE001 - handed to the constructor's thread
            self._failure = exc
            self._ready.set()
            self._sock.close()
            return
        self._ready.set()
        self._loop.run_forever()
        self._loop.run_until_complete(self._stop())
        self._loop.close()

    async def _start(self, app: web.Application) -> None:
        # shutdown_timeout: a request still being answered at the close (a preview waiting
        # for a fresh picture the stopped loop never draws, an action waiting for its answer)
        # is cancelled after HANDLER_GRACE, not awaited for aiohttp's default minute
        self._runner = web.AppRunner(app, access_log=None, handle_signals=False,
                                     keepalive_timeout=self._deadline, logger=_request_logger(),
                                     shutdown_timeout=HANDLER_GRACE)
        await self._runner.setup()
        self._server = await self._loop.create_server(lambda: _Gate(self._admit),
                                                      sock=self._sock)

    def _admit(self, transport: asyncio.BaseTransport):
        """The request handler of a new connection from its peer, or None to close it (the
        module's rules: the per-client cap, then the total cap, where an idle connection of
        the address holding the most gives way)."""
        self._clients = {h: c for h, c in self._clients.items() if not c[1].is_closing()}
        peer = _client(transport)
        held = Counter(address for address, _ in self._clients.values())
        if held[peer] >= PER_CLIENT:
            self._say(f"cap {peer}", "status: %s holds %d connections already; closing its "
                      "next ones", peer, held[peer])
            return None
        if len(self._clients) >= self._max_connections and not self._make_room(peer, held):
            self._say("full", "status: %d connections open and none idle to give way; closing "
                      "a new one from %s", len(self._clients), peer)
            return None
        handler = self._runner.server()
        self._clients[handler] = (peer, transport)
        self._arm(handler)  # the head of its first request must arrive in time
        return handler

    def _make_room(self, peer: str, held: Counter) -> bool:
        """Close the longest-waiting idle connection (between requests, or before its first
        head) of the address holding the most, if that is more than ``peer`` holds."""
        idle = [(-held[address], self._timers[h].when(), h)
                for h, (address, _) in self._clients.items()
                if h in self._timers and held[address] > held[peer]]
        if not idle:
            return False
        _, _, victim = min(idle, key=lambda item: item[:2])
        address, transport = self._clients.pop(victim)
        self._timers.pop(victim).cancel()
        transport.close()
        self._say(f"room {address}", "status: %d connections open; closed an idle one of %s "
                  "(holding %d) for a new one from %s", self._max_connections, address,
                  held[address], peer)
        return True

    def _say(self, kind: str, message: str, *args: object) -> None:
        """A warning about who holds the server, at most every :data:`SAY_EVERY` s per kind."""
        now = time.monotonic()
        if now - self._said.get(kind, -SAY_EVERY) >= SAY_EVERY:
            self._said[kind] = now
            log.warning(message + "; the same again within %.0f s is not logged", *args,
                        SAY_EVERY)

    async def _stop(self) -> None:
        self._server.close()
        await self._runner.cleanup()

    def _arm(self, handler: object) -> None:
        old = self._timers.pop(handler, None)
        if old is not None:
            old.cancel()
        self._timers[handler] = self._loop.call_later(self._head, self._cut_off, handler)

    def _cut_off(self, handler) -> None:
        """No request head arrived in time (or a kept-alive connection idled): close it."""
        self._timers.pop(handler, None)
        transport = getattr(handler, "transport", None)
        if transport is not None:
            transport.close()

    @web.middleware
    async def _guard(self, request: web.Request, handler):
        protocol = request.protocol
        timer = self._timers.pop(protocol, None)
        if timer is not None:
            timer.cancel()
        try:
            if self.token is not None and request.path not in OPEN_PATHS:
                if not self._authorized(request.headers.get("Authorization", "")):
                    return web.Response(status=401, body=b'{"error": "a bearer token is '
                                        b'required"}\n', content_type="application/json",
                                        headers={"WWW-Authenticate": 'Bearer realm="installation"',
                                                 "Cache-Control": "no-store"})
            response = await handler(request)
            response.headers.setdefault("Cache-Control", "no-store")
            response.headers.setdefault("X-Content-Type-Options", "nosniff")
            return response
        finally:
            if protocol.transport is not None:
                self._arm(protocol)

    def _authorized(self, given: str) -> bool:
        """``given`` is the header as aiohttp decoded it: any bytes a client sent (undecodable
        ones as surrogates), compared in constant time with the token's."""
        try:
            given_bytes = given.encode("utf-8", "surrogateescape")
        except UnicodeError:  # a surrogate no byte decodes to: not our token either
            return False
        return hmac.compare_digest(given_bytes, f"Bearer {self.token}".encode())

    # --- the caller's side ---------------------------------------------------------------------
    @property
    def address(self) -> tuple[str, int]:
        """The bound (host, port): the real port when ``listen`` asked for port 0."""
        host, port = self._sock.getsockname()[:2]
        return host, port

    def clients(self) -> dict[str, int]:
        """Open connections by client address (from any thread)."""
        async def count() -> dict[str, int]:
            return dict(Counter(address for address, transport in self._clients.values()
                                if not transport.is_closing()))
        return asyncio.run_coroutine_threadsafe(count(), self._loop).result(timeout=5)

    @property
    def url(self) -> str:
        host, port = self.address
        return f"http://[{host}]:{port}" if ":" in host else f"http://{host}:{port}"

    def close(self, timeout: float = CLOSE_SECONDS) -> None:
        """Stop serving and release the port, waiting at most ``timeout`` for the server's
        thread (the gallery gives what is left of its shutdown's deadline). A thread not ended
        by then is said and left: it is a daemon, and the process leaves past it."""
        try:  # a loop not running yet stops as soon as it runs; a closed one has ended
            self._loop.call_soon_threadsafe(self._loop.stop)
        except RuntimeError:
            pass
        self._thread.join(timeout)
        if self._thread.is_alive():
            log.warning("status server did not stop within %.1f s of being asked; left behind",
                        timeout)

    def __enter__(self) -> "StatusServer":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _client(transport: asyncio.BaseTransport) -> str:
    """The peer's address, IPv4 the same whether it came as itself or mapped into IPv6."""
    peer = transport.get_extra_info("peername")
    address = str(peer[0]) if peer else "?"
    return address[7:] if address.startswith("::ffff:") and "." in address else address


def _bind(host: str, port: int, listen: str) -> socket.socket:
    """The listening socket, made here so a bad address is a one-line error at once."""
    try:
        infos = socket.getaddrinfo(host or None, port, type=socket.SOCK_STREAM,
                                   flags=socket.AI_PASSIVE)
        family, kind, proto, _, address = infos[0]
        sock = socket.socket(family, kind, proto)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind(address)
            sock.listen(64)
            sock.setblocking(False)
        except OSError:
            sock.close()
            raise
    except OSError as exc:  # in use, not an address of this machine, a name DNS cannot find
        why = exc.strerror or str(exc)
        raise UserError(f"status.listen = {toml_value(listen)}: cannot listen there ({why}); "
                        "pick a free port (or 0 for any) on an address of this machine") from None
    return sock
