"""The page's actions as a small REST API under ``/api/v1``, for show controllers.

A show controller (Companion, a lighting desk's HTTP actions, TouchDesigner's Web Client) drives
the runtime as it drives Resolume's: plain verbs on resources, JSON in and out, every answer
described by ``docs/openapi.json`` (OpenAPI 3.1). The routes here only translate: each one is
the page's own action (:mod:`installation.runtime.remote.web_actions`, carried out by the main loop)
or the page's own reading of the board and library (:class:`~.web_routes.Routes`), so the API
and the page can never disagree. The server's guard (the token, the bounds) covers it as it
covers the page.
"""
from __future__ import annotations

from aiohttp import web

from installation.runtime.remote.web_json import json_response

API = "/api/v1"


class Api:
    """The handlers; ``routes`` is the page's :class:`~.web_routes.Routes` (its library cache
    and action queue), which adds these routes before its catch-all."""

    def __init__(self, routes):
        self.routes, self.board = routes, routes.board

    async def state(self, request: web.Request) -> web.Response:
        status, info = self.board.snapshot(), self.board.page_info()
        return json_response({"clip": status["clip"], "state": status["state"],
                              "open": status["open"], "fps": status["fps"],
                              "paused": info.get("paused"), "attract": info.get("attract"),
                              "pinned": info.get("pinned", []), "status": status})

    async def clips(self, request: web.Request) -> web.Response:
        return json_response({"clips": await self.routes.library(self.board.page_info())})

    async def next(self, request: web.Request) -> web.Response:
        return await self.routes.control_action(request, "next")

    async def record(self, request: web.Request) -> web.Response:
        return await self.routes.control_action(request, "record")

    async def attract(self, request: web.Request) -> web.Response:
        return json_response({"attract": self.board.page_info().get("attract")})

    async def set_attract(self, request: web.Request) -> web.Response:
        return await self.routes.control_action(request, "attract")

    async def pins(self, request: web.Request) -> web.Response:
        return json_response({"pinned": self.board.page_info().get("pinned", [])})

    async def pin(self, request: web.Request) -> web.Response:
        return await self.routes.act("pin", name=request.match_info["name"], on=True)

    async def unpin(self, request: web.Request) -> web.Response:
        return await self.routes.act("pin", name=request.match_info["name"], on=False)

    async def play(self, request: web.Request) -> web.Response:
        return await self.routes.act("play", name=request.match_info["name"])


# (method, path, handler name): the API's whole surface, which docs/openapi.json describes
ROUTES = [("GET", "/state", "state"), ("GET", "/clips", "clips"),
          ("POST", "/clips/{name}/play", "play"), ("POST", "/next", "next"),
          ("POST", "/record", "record"), ("GET", "/attract", "attract"),
          ("PUT", "/attract", "set_attract"), ("GET", "/pins", "pins"),
          ("PUT", "/pins/{name}", "pin"), ("DELETE", "/pins/{name}", "unpin")]


def add_api_routes(app: web.Application, routes) -> None:
    api = Api(routes)
    for method, path, handler in ROUTES:
        app.router.add_route(method, API + path, getattr(api, handler))
