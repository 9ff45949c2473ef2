"""The gallery with ``outputs = ["headless", "ndi"]``: the source runs beside the main output,
and a machine where the NDI binding cannot load shows on without it, says so in one log line
and names the part on the status page. The gallery runs for real, unpaced, on a clock that
counts frames drawn."""
from __future__ import annotations

import logging
import os
import re
import sys
from pathlib import Path

os.environ["NDI_CONFIG_DIR"] = str(Path(__file__).with_name("ndi"))  # before libndi loads

import pytest  # noqa: E402

from installation.runtime.display import ShowOutputs  # noqa: E402
from installation.runtime.gallery import Gallery  # noqa: E402
from installation.runtime.remote.board import StatusBoard  # noqa: E402
from runtime_helpers import gallery_config  # noqa: E402


def run(tmp_path, fixture_clips, frames: int = 45):
    cfg = gallery_config(tmp_path, f"replay:{fixture_clips['pendulum']}",
                         display=f'outputs = ["png", "ndi"]\nndi_name = "vt-gallery-test"\n'
                                 f'size = [160, 120]\npath = "{tmp_path / "png"}"')
    board, seen = StatusBoard(), []

    def watch(g: Gallery) -> None:
        seen.append(g.parts.output)
        if g.frames_drawn >= frames:
            g.stop_requested.set()

    holder: list[Gallery] = []
    gallery = Gallery(cfg, seconds=600.0, board=board, pace=False, on_frame=watch,
                      clock=lambda: holder[0].frames_drawn / 30.0 if holder else 0.0)
    holder.append(gallery)
    assert gallery.run() == 0
    return board, seen[-1], sorted((tmp_path / "png").glob("*.png"))


def test_the_ndi_source_runs_beside_the_main_output(tmp_path, fixture_clips):
    pytest.importorskip("cyndilib")
    board, output, pngs = run(tmp_path, fixture_clips)
    assert isinstance(output, ShowOutputs) and len(pngs) == 45
    device = board.snapshot()["devices"]["ndi"]
    assert device["state"] == "ok" and "vt-gallery-test" in device["detail"]
    assert re.fullmatch(r"sending as .+ \(vt-gallery-test\); 0 receivers; \d+ frames skipped "
                        r"for the network", device["detail"]), device["detail"]
    assert output.ndi.frames == 45 and output.ndi.sent >= 1 and output.ndi.failure is None


def test_a_missing_ndi_binding_is_one_line_and_the_show_goes_on(tmp_path, fixture_clips,
                                                                  monkeypatch, caplog):
    monkeypatch.setitem(sys.modules, "cyndilib.sender", None)  # as if it were not installed
    with caplog.at_level(logging.WARNING):
        board, output, pngs = run(tmp_path, fixture_clips)
    assert not isinstance(output, ShowOutputs) and len(pngs) == 45  # the show went on
    lines = [r.getMessage() for r in caplog.records if "NDI" in r.getMessage()]
    assert len(lines) == 1 and lines[0].startswith("NDI output off: the NDI binding cannot load")
    device = board.snapshot()["devices"]["ndi"]
    assert device["state"] == "missing" and "pip install cyndilib" in device["detail"]
