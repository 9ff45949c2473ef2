"""The gallery portrait's matted frames (issue 24, clause 4): the portrait matte part prepares
each portrait clip's frames ahead of the drawing; once it has caught up, the gallery's portrait
seen from 30 degrees either side is the matted one (the void filled to at most 15%, nothing
flying off the subject) where the torn mesh it falls back to is not; the drawing never waits
for a matte (a frame whose matte is being made is drawn torn, at once); in the gallery the part
is supervised and its frames are drawn."""
from __future__ import annotations

import dataclasses
import itertools
import threading
from types import SimpleNamespace

import numpy as np
import pytest

import render
from capture.depth_frames import read_depth
from depth_clip import generate_depth_clip
from helpers import wait_for
from installation.depth import portrait_measures as measures
from installation.depth.matte import portrait_matte
from installation.runtime.frames import FileFrames
from installation.runtime.gallery import Gallery
from installation.runtime.parts.portrait_display import PortraitDisplay
from installation.runtime.parts.portrait_mattes import PortraitMattes
from test_runtime_portrait import Recorded, config

SIZE = (320, 180)  # the off-axis test's size: the bounds hold there on this fixture
FRAMES = 6
SHOW = SimpleNamespace(clip_id="portrait", masks=[np.ones(SIZE[::-1], np.float32)])


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    return generate_depth_clip(tmp_path_factory.mktemp("mattes"), frames=FRAMES, size=SIZE,
                               seed=3, outliers=0.3)


class Stage:
    """The gallery's portrait as the gallery builds it: the flat renderer, the display and its
    matte part over one store, drawn from here (the drawing thread)."""

    def __init__(self, clip, stack, **part):
        self.store = FileFrames(str(clip / "video.avi"))
        stack.callback(self.store.close)
        stores = {"portrait": self.store}
        context = stack.enter_context(render.create_context(headless=True, size=SIZE))
        self.flat = stack.enter_context(render.Renderer(
            context, SIZE, SIZE, frame_provider=lambda c, i: self.store.get(i)))
        self.flat.set_regions(SHOW.masks)
        self.mattes = PortraitMattes(stores, SIZE, **part)
        self.display = stack.enter_context(PortraitDisplay(context, self.flat, stores, 30.0,
                                                           mattes=self.mattes))

    def draw(self, index: int, yaw: float = 0.0) -> np.ndarray:
        layers = [render.RegionLayer(0, ("portrait", index))]
        self.flat.draw(layers)
        self.display.orbit.view = self.display.orbit.rest = (yaw, 0.0)  # the view stays there
        shown = self.display.picture(layers, SHOW, None)
        assert shown is self.display.portrait
        return shown.read()

    def painted_silhouette(self, index: int, yaw: float) -> np.ndarray:
        """The subject as the last portrait drew frame ``index``'s matted mesh, painted flat
        (its matte's colour over the plate's other one), from ``yaw``."""
        mesh = self.mattes.ready(("portrait", index))
        plate = mesh.plate.copy()
        plate[..., :3] = measures.OTHER[::-1]  # the plate is RGB; its alpha stays
        portrait = self.display.portrait
        portrait.draw(measures.painted(mesh.alpha), dataclasses.replace(mesh, plate=plate),
                      view=(yaw, 0.0))
        return measures.silhouette(portrait.read())


def test_caught_up_the_off_axis_portrait_is_matted(clip):
    from contextlib import ExitStack
    ticks = itertools.count()
    with ExitStack() as stack:
        stage = Stage(clip, stack, clock=lambda: float(next(ticks)))
        torn = stage.draw(2, 30.0)  # nothing prepared yet: the torn mesh, and the part hears
        assert not stage.display.matted
        assert measures.hard_black(torn) > 0.15  # so the bound below can fail
        beats = []
        while stage.mattes.step():  # the part's steps, here: one frame each
            beats.append(stage.mattes.heartbeat)
        assert stage.mattes.prepared == FRAMES  # the missed frame first, then onward
        assert [k[1] for k in stage.mattes.cached()[0]] == [2, 3, 4, 5, 0, 1]
        assert all(b > a for a, b in zip(beats, beats[1:]))  # it beat within every frame
        for index, yaw in itertools.product(range(FRAMES), (-30.0, 30.0)):
            image = stage.draw(index, yaw)
            assert stage.display.matted, (index, yaw)
            assert measures.hard_black(image) <= 0.15, (index, yaw, measures.hard_black(image))
            assert measures.specks(stage.painted_silhouette(index, yaw)) == 0, (index, yaw)
        # the front view is still the frame: the subject over its own plate
        front = stage.draw(2)
        diff = np.abs(front.astype(int) - stage.flat.read()).max(axis=2)[2:-2, 2:-2]
        assert diff.mean() < 3, diff.mean()


def test_the_drawing_never_waits_on_a_matte(clip):
    """The part is held inside frame 0's matte: the drawing goes on, torn, frame after frame;
    let go, frame 0 comes back matted."""
    from contextlib import ExitStack
    inside, go_on = threading.Event(), threading.Event()

    def held_matte(colour, depth):
        inside.set()
        assert go_on.wait(120), "never let go"
        return portrait_matte(colour, depth)
    with ExitStack() as stack:
        stage = Stage(clip, stack, matte=held_matte)
        stage.mattes.start()
        stack.callback(stage.mattes.stop)
        stack.callback(go_on.set)
        stage.draw(0, 20.0)
        wait_for(inside.is_set, what="the part inside a matte")
        for index in (0, 1, 2, 0):
            stage.draw(index, 20.0)
            assert not stage.display.matted and not go_on.is_set()
        go_on.set()
        wait_for(lambda: stage.mattes.ready(("portrait", 0)) is not None,
                 what="frame 0 matted")
        image = stage.draw(0, 20.0)
        assert stage.display.matted
        pivot = stage.display.portrait.pivot_mm
        assert pivot is not None and 0 < pivot < float(read_depth(clip, 0).max())
        assert measures.hard_black(image) <= 0.02


def test_the_gallery_draws_the_parts_matted_frames(tmp_path):
    """With [display] portrait on, the matte part is one of the supervisor's: the portrait
    clip's first frames are drawn torn, and once the part has prepared them, matted."""
    generate_depth_clip(tmp_path / "library", "portrait", frames=30, size=(160, 120), seed=4)
    recorded = Recorded()
    matted = []

    def on_frame(g):
        recorded(g)
        matted.append(g.parts.portrait.portrait is not None and g.parts.portrait.matted)
        if sum(matted) >= 10:
            g.stop_requested.set()
    gallery = Gallery(config(tmp_path, True), seconds=120.0, on_frame=on_frame)
    assert gallery.run() == 0
    part = gallery.parts.portrait.mattes
    assert part in gallery.parts.supervisor.parts and part.restarts == 0
    assert sum(matted) >= 10 and part.prepared >= 1
    first = next(i for i, r in enumerate(recorded.rows) if r["portrait"] is not None)
    assert not matted[first]  # the first portrait frame was drawn before any matte was made


def test_the_cache_is_bounded_and_does_not_churn(clip):
    """A budget of three frames for a six-frame clip: ahead of the drawing the part stops at
    three (it does not make frames it could not keep); a miss is made and evicts the
    least recently drawn; a clip that leaves the stores leaves the cache."""
    store = FileFrames(str(clip / "video.avi"))
    stores = {"portrait": store}
    one = PortraitMattes(stores, SIZE)
    one.show({"portrait"})
    one.step()
    size = one.cached()[1]
    one.teardown()
    mattes = PortraitMattes(stores, SIZE, budget=3 * size)
    mattes.show({"portrait"})
    steps = 0
    while mattes.step():
        steps += 1
        assert steps <= FRAMES, "the part goes on making frames it cannot keep"
    assert mattes.cached() == ([("portrait", i) for i in range(3)], 3 * size)
    assert mattes.prepared == 3
    for i in (1, 0, 2):  # drawn in this order: 1 is now the least recently drawn
        assert mattes.ready(("portrait", i)) is not None
    assert mattes.ready(("portrait", 5)) is None  # a miss
    assert mattes.step() and not mattes.step()
    assert mattes.cached() == ([("portrait", i) for i in (0, 2, 5)], 3 * size)
    del stores["portrait"]
    assert not mattes.step() and mattes.cached() == ([], 0)
    mattes.teardown()
    store.close()
