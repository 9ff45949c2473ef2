"""``/api/v1`` against docs/openapi.json: every endpoint the server has is in the file, every
one is called on the real installation (headless, on a replayed camera), and each answer's
status is one the file lists for it and its body validates against the file's schema."""
from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest

from installation.runtime.remote.board import StatusBoard
from installation.runtime.remote.web_api import API, ROUTES
from installation.runtime.remote.web_server import StatusServer
from web_helpers import TOKEN, RunningGallery, call, wait_for

DOC = json.loads((Path(__file__).parents[1] / "docs" / "openapi.json").read_text())


class Checker:
    """Calls the API and checks each answer against the file; remembers what it saw."""

    def __init__(self, url: str, token: str | None):
        self.url, self.token = url, token
        self.seen: set[tuple[str, str, int]] = set()

    def __call__(self, method: str, path: str, body: object = None, token: object = "default",
                 raw: bytes | None = None) -> tuple[int, dict]:
        template = next(t for m, t, _ in ROUTES if m == method and _matches(t, path))
        code, headers, data = call(self.url + API + path, method, body,
                                   self.token if token == "default" else token, raw=raw)
        answer = json.loads(data)
        responses = DOC["paths"][template][method.lower()]["responses"]
        assert str(code) in responses, f"{method} {path}: {code} is not in the file ({answer})"
        response = _resolve(responses[str(code)])
        assert headers["Content-Type"].startswith("application/json")
        schema = response["content"]["application/json"]["schema"]
        jsonschema.validate(answer, {**schema, "components": DOC["components"]},
                            cls=jsonschema.Draft202012Validator)
        self.seen.add((method, template, code))
        return code, answer


def _matches(template: str, path: str) -> bool:
    parts, given = template.split("/"), path.split("/")
    return len(parts) == len(given) and all(p.startswith("{") or p == g
                                            for p, g in zip(parts, given))


def _resolve(item: dict) -> dict:
    while "$ref" in item:
        node = DOC
        for key in item["$ref"].lstrip("#/").split("/"):
            node = node[key]
        item = node
    return item


def test_the_file_describes_exactly_the_server_routes():
    documented = {(method.upper(), path) for path, ops in DOC["paths"].items() for method in ops}
    assert documented == {(method, path) for method, path, _ in ROUTES}
    assert DOC["openapi"].startswith("3.1")
    for schema in DOC["components"]["schemas"].values():
        jsonschema.Draft202012Validator.check_schema(schema)


def test_before_the_installation_runs_reads_answer_and_actions_are_503():
    with StatusServer(StatusBoard(), "127.0.0.1:0") as server:
        api = Checker(server.url, None)
        code, state = api("GET", "/state")
        assert code == 200 and state["paused"] is None and state["status"]["state"] == "starting"
        assert api("GET", "/attract") == (200, {"attract": None})
        for method, path in (("POST", "/next"), ("POST", "/record"), ("PUT", "/pins/a"),
                             ("POST", "/clips/a/play")):
            assert api(method, path, {})[0] == 503
        assert api("PUT", "/attract", {"on": True})[0] == 503


@pytest.mark.realtime
def test_every_endpoint_on_the_running_installation(tmp_path, fixture_clips):
    g = RunningGallery(tmp_path, fixture_clips["back_and_forth"],
                       {"first": fixture_clips["pendulum"],
                        "second": fixture_clips["two_pendulums"]}, "127.0.0.1:9")
    try:
        api = Checker(g.url, TOKEN)
        wait_for(lambda: all(c["ready"] for c in api("GET", "/clips")[1]["clips"])
                 and api("GET", "/state")[1]["clip"], 240, what="both clips prepared")
        assert api("GET", "/state", token=None)[0] == 401

        code, clips = api("GET", "/clips")
        assert [c["name"] for c in clips["clips"]] == ["first", "second"]
        code, answer = api("POST", "/clips/second/play")
        assert (code, answer["clip"]) == (200, "second")
        wait_for(lambda: api("GET", "/state")[1]["clip"] == "second", what="second on screen")
        code, answer = api("POST", "/next")
        assert (code, answer["clip"]) == (200, "first")
        assert api("POST", "/clips/third/play")[0] == 404
        assert api("POST", "/clips/.hidden/play")[0] == 400

        assert api("GET", "/pins") == (200, {"pinned": []})
        assert api("PUT", "/pins/first") == (200, {"ok": True, "clip": "first", "pinned": True})
        # the board is told after the answer goes out (web_actions.run_pending): wait for it
        wait_for(lambda: api("GET", "/pins") == (200, {"pinned": ["first"]}), what="the pin")
        assert api("GET", "/clips")[1]["clips"][0]["pinned"] is True
        assert api("DELETE", "/pins/first")[1]["pinned"] is False
        assert api("PUT", "/pins/third")[0] == 404 and api("DELETE", "/pins/.x")[0] == 400

        assert api("PUT", "/attract", {"on": False}) == (200, {"ok": True, "attract": False})
        wait_for(lambda: api("GET", "/attract") == (200, {"attract": False}), what="attract off")
        assert api("GET", "/state")[1]["attract"] is False
        assert api("PUT", "/attract", {})[0] == 400
        assert api("PUT", "/attract", raw=b"on")[0] == 400

        assert api("POST", "/record") == (200, {"ok": True, "recording": True})
        wait_for(lambda: g.gallery.parts.camera.recording, what="the recording to start")
        assert api("POST", "/record")[0] == 409  # one runs already (for 2 s)
    finally:
        g.stop()
    missing = {(m, t) for m, t, _ in ROUTES} - {(m, t) for m, t, c in api.seen if c == 200}
    assert not missing, f"never answered 200: {missing}"
