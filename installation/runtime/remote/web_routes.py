"""The status server's routes: ``/status`` and ``/metrics`` as they always were, the page, its
state and pictures, and the actions.

Anything slow (reading the library, decoding a thumbnail, encoding the preview) runs in the
loop's default executor, so one slow request never holds up the others. Answers are JSON, with
``error`` and a sentence on a 4xx; JSON never carries a raw ``<`` (clip names and log lines may
hold markup), and the page puts every such string in as text, never as HTML.
"""
from __future__ import annotations

import asyncio
import json
import time
from importlib import resources

import cv2
from aiohttp import web

from capture import ClipLibrary
from installation.runtime.remote.web_actions import ActionError, clip_name
from installation.runtime.remote.web_api import add_api_routes
from installation.runtime.remote.web_json import error, json_response

ACTION_SECONDS = 5.0  # for the main loop to answer an action (it drains every frame)
LIBRARY_SECONDS = 2.0  # a library listing is reused this long (the page polls every second)
THUMB_WIDTH = 160
PREVIEW_WIDTH = 480  # pixels: enough for a phone, quick to encode and send
PREVIEW_QUALITY = 75
PREVIEW_WAIT_SECONDS = 2.0  # for the loop's first picture once asked (it hands one over at 5/s)
PREVIEW_POLL_SECONDS = 0.02
PAGE_FILES = {"/": ("index.html", "text/html"), "/page.js": ("page.js", "text/javascript"),
              "/page.css": ("page.css", "text/css")}
ENDPOINTS = ["/", "/status", "/metrics", "/page/state", "/preview.jpg", "/control/next",
             "/control/record", "/control/pause", "/control/resume", "/control/attract",
             "/clips/NAME/pin", "/clips/NAME/play", "/clips/NAME/thumb.jpg", "DELETE /clips/NAME",
             "/api/v1/... (docs/openapi.json)"]


class Routes:
    def __init__(self, board, deadline: float):
        self.board, self.deadline = board, deadline
        self._library: tuple[float, str, list[dict]] | None = None
        self._thumbs: dict[tuple[str, str], bytes] = {}
        self._jpeg: tuple[int, bytes] | None = None
        self._jpeg_lock = asyncio.Lock()
        self._stale = -1  # the board's picture number that is known to be old

    # --- as before ---------------------------------------------------------------------------
    async def status(self, request: web.Request) -> web.Response:
        body = json.dumps(self.board.snapshot(), indent=2).encode() + b"\n"
        return web.Response(body=body, content_type="application/json")

    async def metrics(self, request: web.Request) -> web.Response:
        return web.Response(body=self.board.metrics().encode(),
                            headers={"Content-Type": "text/plain; version=0.0.4; charset=utf-8"})

    async def not_found(self, request: web.Request) -> web.Response:
        return json_response({"error": "not found", "endpoints": ENDPOINTS}, 404)

    # --- the page ----------------------------------------------------------------------------
    async def page_file(self, request: web.Request) -> web.Response:
        name, kind = PAGE_FILES[request.path]
        body = resources.files("installation.runtime.remote.web_page").joinpath(name).read_bytes()
        return web.Response(body=body, content_type=kind, charset="utf-8",
                            headers={"Content-Security-Policy": "default-src 'self'; img-src "
                                     "'self' blob:; frame-ancestors 'none'"})

    async def page_state(self, request: web.Request) -> web.Response:
        info = self.board.page_info()
        clips = await self.library(info)
        for key in ("library_root", "ready", "rate_notes"):
            info.pop(key, None)
        return json_response({"status": self.board.snapshot(), "library": clips, **info})

    async def library(self, info: dict) -> list[dict]:
        """The library's clips as the page and the API show them, from ``info`` (the board's
        page info): pinned, ready (prepared to play) and a note where a clip cannot jump as
        often as asked; no path on the server."""
        root = info.get("library_root")
        pinned, ready = set(info.get("pinned") or ()), set(info.get("ready") or ())
        notes = info.get("rate_notes") or {}
        clips = await self._clips(root) if root else []
        for clip in clips:
            clip["pinned"], clip["ready"] = clip["name"] in pinned, clip["name"] in ready
            clip["note"] = notes.get(clip["name"])
            del clip["video"]  # the thumbnail route reads it
        return clips

    async def _clips(self, root: str) -> list[dict]:
        now = time.monotonic()
        cached = self._library
        if cached is None or cached[1] != root or now - cached[0] > LIBRARY_SECONDS:
            clips = await asyncio.get_running_loop().run_in_executor(None, _list_library, root)
            self._library = cached = (now, root, clips)
        return [dict(c) for c in cached[2]]

    async def thumb(self, request: web.Request) -> web.Response:
        root = self.board.page_info().get("library_root")
        try:
            name = clip_name(request.match_info["name"])
        except ActionError as exc:
            return error(exc.status, str(exc))
        clip = next((c for c in (await self._clips(root) if root else []) if c["name"] == name),
                    None)
        if clip is None:
            return error(404, f"no clip named {name!r} in the library")
        key = (name, clip["created"])
        if key not in self._thumbs:
            jpeg = await asyncio.get_running_loop().run_in_executor(None, _thumbnail,
                                                                    clip["video"])
            if jpeg is None:
                return error(409, f"clip {name!r} has no frame to show")
            if len(self._thumbs) > 256:  # bounded: old clips' pictures go
                self._thumbs.clear()
            self._thumbs[key] = jpeg
        return web.Response(body=self._thumbs[key], content_type="image/jpeg",
                            headers={"Cache-Control": "max-age=3600"})

    async def preview(self, request: web.Request) -> web.Response:
        """The output frame the loop last handed over, as JPEG. Asking makes the loop hand
        pictures over for a few seconds (at its bounded rate); each is encoded once. Where
        nobody watched lately, what the board holds is old or nothing: the answer waits (at
        most :data:`PREVIEW_WAIT_SECONDS`) for the first fresh picture instead."""
        async with self._jpeg_lock:
            if not self.board.preview_wanted():  # what the board holds was drawn before
                self._stale = self.board.preview()[0]  # anybody looked (or is nothing)
            self.board.ask_preview()
            seq, image = self.board.preview()
            end = time.monotonic() + PREVIEW_WAIT_SECONDS
            while seq == self._stale and time.monotonic() < end:
                await asyncio.sleep(PREVIEW_POLL_SECONDS)
                seq, image = self.board.preview()
            if seq == self._stale or image is None:
                return error(503, "no picture yet: the installation handed none over within "
                                  f"{PREVIEW_WAIT_SECONDS:.0f} s; ask again in a moment")
            if self._jpeg is None or self._jpeg[0] != seq:
                jpeg = await asyncio.get_running_loop().run_in_executor(
                    None, lambda: _jpeg(_narrow(image, PREVIEW_WIDTH), PREVIEW_QUALITY))
                self._jpeg = (seq, jpeg)
            return web.Response(body=self._jpeg[1], content_type="image/jpeg")

    # --- actions -----------------------------------------------------------------------------
    async def control(self, request: web.Request) -> web.Response:
        return await self.control_action(request, request.match_info["action"])

    async def control_action(self, request: web.Request, action: str) -> web.Response:
        """``action`` with the request's JSON body (attract's ``on``)."""
        body = await self._body(request)
        if isinstance(body, web.Response):
            return body
        args = {"on": body.get("on")} if action == "attract" else {}
        return await self.act(action, **args)

    async def midi_learn(self, request: web.Request) -> web.Response:
        """MIDI learn: the next control moved on the MIDI controller is mapped to ``target``."""
        return await self.act("midi_learn", target=request.match_info["target"])

    async def pin(self, request: web.Request) -> web.Response:
        body = await self._body(request)
        if isinstance(body, web.Response):
            return body
        return await self.act("pin", name=request.match_info["name"], on=body.get("on", True))

    async def play(self, request: web.Request) -> web.Response:
        return await self.act("play", name=request.match_info["name"])

    async def delete(self, request: web.Request) -> web.Response:
        return await self.act("delete", name=request.match_info["name"])

    async def _body(self, request: web.Request) -> dict | web.Response:
        try:
            raw = await asyncio.wait_for(request.read(), self.deadline)
        except asyncio.TimeoutError:
            return error(408, "the request body took too long to arrive")
        except web.HTTPRequestEntityTooLarge:
            return error(413, "the request body is too large; actions take a few bytes of JSON")
        if not raw.strip():
            return {}
        try:
            body = json.loads(raw)
        except (ValueError, UnicodeDecodeError, RecursionError):  # too deep is not JSON either
            return error(400, 'the body is not JSON; send e.g. {"on": true}')
        return body if isinstance(body, dict) else error(400, "the body must be a JSON object")

    async def act(self, action: str, **args: object) -> web.Response:
        try:
            if "name" in args:  # a bad name is refused here, running or not
                clip_name(args["name"])
        except ActionError as exc:
            return error(exc.status, str(exc))
        future = self.board.controls.submit(action, **args)
        try:
            answer = await asyncio.wait_for(asyncio.wrap_future(future), ACTION_SECONDS)
        except ActionError as exc:
            return error(exc.status, str(exc))
        except asyncio.TimeoutError:
            return error(503, f"the installation did not answer within {ACTION_SECONDS:.0f} s")
        return json_response({"ok": True, **answer})


def add_routes(app: web.Application, board, deadline: float) -> None:
    r = Routes(board, deadline)
    app.router.add_get("/status", r.status)
    app.router.add_get("/metrics", r.metrics)
    for path in PAGE_FILES:
        app.router.add_get(path, r.page_file)
    app.router.add_get("/page/state", r.page_state)
    app.router.add_get("/preview.jpg", r.preview)
    app.router.add_post("/control/{action:next|record|pause|resume|attract}", r.control)
    app.router.add_post("/control/midi-learn/{target}", r.midi_learn)
    app.router.add_post("/clips/{name}/pin", r.pin)
    app.router.add_post("/clips/{name}/play", r.play)
    app.router.add_get("/clips/{name}/thumb.jpg", r.thumb)
    app.router.add_delete("/clips/{name}", r.delete)
    add_api_routes(app, r)  # /api/v1/...: the same actions for show controllers
    app.router.add_route("*", "/{tail:.*}", r.not_found)


def _list_library(root: str) -> list[dict]:
    return [{"name": c.name, "source": c.source, "duration": round(c.duration, 2),
             "frames": c.frames, "created": c.created, "video": c.video}
            for c in ClipLibrary(root, recover=False).clips()]


def _thumbnail(video: str) -> bytes | None:
    cap = cv2.VideoCapture(video)
    try:
        ok, frame = cap.read()
    finally:
        cap.release()
    if not ok:
        return None
    return _jpeg(_narrow(frame, THUMB_WIDTH), 80)


def _narrow(image, width: int):
    """``image`` scaled down to ``width`` pixels across (as it is if it is no wider)."""
    h, w = image.shape[:2]
    if w <= width:
        return image
    return cv2.resize(image, (width, max(1, round(h * width / w))), interpolation=cv2.INTER_AREA)


def _jpeg(image, quality: int) -> bytes:
    ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError("JPEG encoding failed")
    return data.tobytes()
