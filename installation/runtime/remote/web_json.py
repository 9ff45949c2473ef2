"""The status server's JSON answers, shared by the page's routes and the API's: indented, and
never a raw ``<`` (clip names and log lines may hold markup), so no answer can be read as
HTML; a refusal is ``{"error": "a sentence"}``."""
from __future__ import annotations

import json

from aiohttp import web


def json_response(data: object, status: int = 200) -> web.Response:
    body = json.dumps(data, indent=2).replace("<", "\\u003c").encode() + b"\n"
    return web.Response(status=status, body=body, content_type="application/json")


def error(status: int, message: str) -> web.Response:
    return json_response({"error": message}, status)
