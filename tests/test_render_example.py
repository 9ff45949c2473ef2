"""The end-to-end example in render's package docstring runs as written."""
from __future__ import annotations

import re
import textwrap

import cv2

import render


def test_package_docstring_example_writes_a_video(tmp_path, monkeypatch):
    code = re.search(r"writing a video::\n\n(.*?)\n\n\S", render.__doc__, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    exec(textwrap.dedent(code), {})
    capture = cv2.VideoCapture(str(tmp_path / "out.avi"))
    assert capture.get(cv2.CAP_PROP_FRAME_COUNT) == 29
    assert (capture.get(cv2.CAP_PROP_FRAME_WIDTH),
            capture.get(cv2.CAP_PROP_FRAME_HEIGHT)) == (1280, 720)
    capture.release()
