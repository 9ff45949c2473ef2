"""The status server: aiohttp on its own event-loop thread, for the page, Prometheus and actions.

Why asynchronous: a page with a live preview, polling and actions keeps several connections
open; a thread per connection lets slow clients pile up threads, while one event loop serves
them all from one thread, and the picture's thread never waits on a client (it only writes to
the board). The bounds a server on a gallery's network needs:

* at most :data:`~installation.runtime.status.MAX_CONNECTIONS` connections at once; one more is
  closed as soon as it is accepted;
* a request's headers must all arrive within
  :data:`~installation.runtime.status.REQUEST_SECONDS` (a client dripping bytes is cut off), a
  body too, and a body is at most :data:`MAX_BODY` bytes;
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

from aiohttp import web

from installation.errors import UserError
from installation.runtime.config import is_loopback, parse_listen, toml_value

log = logging.getLogger(__name__)

MAX_BODY = 16 * 1024  # an action's JSON body is a few bytes
OPEN_PATHS = frozenset({"/", "/page.js", "/page.css"})  # the shell: no state, no action
SAY_EVERY = 60.0  # seconds between two log lines about the same kind of bad request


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


class _Refused(asyncio.Protocol):
    """A connection over the cap: closed as soon as it is accepted."""

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        transport.close()


class StatusServer:
    """Serves ``board`` on ``listen`` ("host:port"; port 0 picks a free one, see ``address``)."""

    def __init__(self, board, listen: str = "127.0.0.1:8321", token: str | None = None):
        from installation.runtime import status as limits  # read now: tests lower them
        from installation.runtime.web_routes import add_routes

        host, port = parse_listen(listen)
        if token is None and not is_loopback(host):
            raise UserError(f"the status endpoint on {listen} is reachable from other machines; "
                            "give it a token (status.token)")
        self.board, self.token = board, token
        self._max_connections, self._deadline = limits.MAX_CONNECTIONS, limits.REQUEST_SECONDS
        self._sock = _bind(host, port, listen)
        self._loop = asyncio.new_event_loop()
        self._timers: dict[object, asyncio.TimerHandle] = {}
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
        self._runner = web.AppRunner(app, access_log=None, handle_signals=False,
                                     keepalive_timeout=self._deadline, logger=_request_logger())
        await self._runner.setup()
        server = self._runner.server

        def protocol() -> asyncio.Protocol:
            if len(server.connections) >= self._max_connections:
                log.debug("status: %d connections open; refusing one", self._max_connections)
                return _Refused()
            handler = server()
            # the headers of the first request must arrive in time; each request re-arms it
            self._arm(handler)
            return handler

        self._server = await self._loop.create_server(protocol, sock=self._sock)

    async def _stop(self) -> None:
        self._server.close()
        await self._runner.cleanup()

    def _arm(self, handler: object) -> None:
        old = self._timers.pop(handler, None)
        if old is not None:
            old.cancel()
        self._timers[handler] = self._loop.call_later(self._deadline, self._cut_off, handler)

    def _cut_off(self, handler) -> None:
        """No whole request arrived in time (or a kept-alive connection idled): close it."""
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

    @property
    def url(self) -> str:
        host, port = self.address
        return f"http://[{host}]:{port}" if ":" in host else f"http://{host}:{port}"

    def close(self) -> None:
        """Stop serving and release the port."""
        if self._loop.is_running():
            self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(timeout=5)

    def __enter__(self) -> "StatusServer":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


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
