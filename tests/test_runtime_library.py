"""The library under the running gallery: retention as each recording finishes, clips removed
while they are listed, prepared or shown."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

import capture.library as library_module
from capture import ClipLibrary, Recorder, load_clip
from helpers import next_millisecond
from installation.runtime.assemble import texture_settings
from installation.runtime.frames import FileFrames
from installation.runtime.gallery import Gallery
from installation.runtime.library_keeper import LibraryKeeper
from installation.runtime.parts.catalog import Catalog
from installation.runtime.remote.web_actions import GalleryActions
from runtime_helpers import gallery_config, some_parts


def record(lib: ClipLibrary, clip_path, name: str):
    frames = load_clip(str(clip_path)).frames
    rec = Recorder(lib).start(name, fps=30.0, size=(frames.shape[2], frames.shape[1]),
                              source="test")
    for f in frames:
        rec.write(f)
    next_millisecond()  # distinct creation times
    return rec.finish()


def test_retention_runs_when_a_recording_finishes_and_spares_the_screen(tmp_path,
                                                                       fixture_clips):
    cfg = gallery_config(tmp_path, "v4l2:0",
                         library=f'store = "{tmp_path / "library"}"\nmax_clips = 2')
    gallery = Gallery(cfg)
    lib = ClipLibrary(str(cfg.library.store))
    catalog = Catalog(lib, texture_settings(cfg), (160, 120))
    gallery.parts = some_parts(library=lib, catalog=catalog,
                               keeper=LibraryKeeper(lib, catalog, gallery.pond,
                                                    cfg.library.max_clips,
                                                    cfg.library.max_bytes),
                               actions=GalleryActions(gallery, gallery.board.controls, lib.root))
    newest = [record(lib, fixture_clips["dead_end"], n) for n in ("a", "b", "c", "d")][-1]
    gallery.show = SimpleNamespace(clip_id="a")  # the oldest clip is on screen
    gallery.on_recorded(newest)
    assert sorted(lib.names()) == ["a", "d"]  # b and c went; a stays while it is shown
    gallery.show = SimpleNamespace(clip_id="d")
    gallery.on_recorded(record(lib, fixture_clips["dead_end"], "e"))
    assert sorted(lib.names()) == ["d", "e"]


def test_a_clip_removed_from_the_library_leaves_the_catalog(tmp_path, fixture_clips):
    lib = ClipLibrary(str(tmp_path / "library"))
    record(lib, fixture_clips["pendulum"], "a")
    catalog = Catalog(lib, texture_settings(gallery_config(tmp_path, "v4l2:0")), (80, 60),
                      rescan_seconds=0.0)
    assert catalog.step() and [c.clip_id for c in catalog.ready()] == ["a"]
    store = catalog.ready()[0].store
    lib.remove("a")
    catalog.step()
    assert catalog.ready() == [] and catalog.ready_names() == []
    assert store._cap is None  # its file handle was released


def test_a_closed_file_store_opens_its_file_again(fixture_clips):
    path = str(fixture_clips["pendulum"])
    store = FileFrames(path, (80, 60))
    first = store.get(3).copy()
    store.close()
    assert np.array_equal(store.get(4), FileFrames(path, (80, 60)).get(4))
    assert np.array_equal(store.get(3), first)


def test_a_scan_racing_a_removal_reports_no_damage(tmp_path, fixture_clips, monkeypatch):
    lib = ClipLibrary(str(tmp_path / "library"))
    for n in ("a", "b", "c"):
        record(lib, fixture_clips["dead_end"], n)
    real_read = library_module.read_clip

    def read_while_removed(folder):
        if folder.endswith("b"):
            lib.remove("b")  # retention on another thread gets there first
        return real_read(folder)

    monkeypatch.setattr(library_module, "read_clip", read_while_removed)
    clips, problems = lib.scan()
    assert [c.name for c in clips] == ["a", "c"] and problems == []
