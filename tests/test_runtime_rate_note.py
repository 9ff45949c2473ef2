"""A gallery clip that cannot jump as often as asked says so: in the log and in the page's clip
list, with the same line the command line prints."""
from __future__ import annotations

from helpers import ROOT
from installation.runtime.parts.prepare import TextureSettings, prepare_clip
from installation.texture.analysis import TextureParams

TREE = str(ROOT / "fixtures" / "real" / "tree.avi")


def test_a_clip_out_of_reach_carries_its_note():
    slow = prepare_clip(TREE, "tree", (160, 120), TextureSettings(TextureParams(jump_rate=0.25)))
    assert slow.rate_note.startswith("this clip cannot jump less than")
    assert "its good jumps are few" in slow.rate_note
    fine = prepare_clip(TREE, "tree", (160, 120), TextureSettings(TextureParams(jump_rate=1.0)))
    assert fine.rate_note is None
