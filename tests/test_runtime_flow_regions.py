"""Flow regions in the gallery: a region file's ``"mode": "flow"`` makes a region stream along
the clip's measured motion while the region beside it plays as a frame-jumping texture; the
controller bends the flow; a clip change and the shutdown release the flow's GL objects.

The clip is made here: the flow fixture's river (known speed and direction) on the left, a
pendulum (a motion a texture loops by jumping) on the right."""
from __future__ import annotations

import json
from dataclasses import replace

import cv2
import numpy as np
import pytest

import flow_clip
import generate
from capture import ClipLibrary, Recorder
from installation.controllers import Steering
from installation.flow.measure import LIMITS, angle_between, eroded, motion, steps
from installation.regions.mask_files import regions_from_config
from installation.regions.region import Region
from installation.runtime.frames import FileFrames, FrameStore
from installation.runtime.gallery import Gallery
from installation.runtime.parts.prepare import prepare_flows
from runtime_helpers import gallery_config

RIVER_W, PANEL_W, H, FRAMES, FPS = 160, 96, 120, 120, 30.0
SIZE = (RIVER_W + PANEL_W, H)
PENDULUM_PERIOD = 30
LEFT = [[0, 0], [RIVER_W - 1, 0], [RIVER_W - 1, H - 1], [0, H - 1]]
RIGHT = [[RIVER_W, 0], [SIZE[0] - 1, 0], [SIZE[0] - 1, H - 1], [RIVER_W, H - 1]]
UNSTEERED, STEERED = 60, 45  # frames measured before and while the stick is held down


def composite_clip() -> np.ndarray:
    """The river beside a pendulum, (FRAMES, H, W, 3) BGR, seeded."""
    river = flow_clip.make_river(flow_clip.RiverSpec(width=RIVER_W, height=H, frames=FRAMES))
    rng = np.random.default_rng(3)
    frames = np.empty((FRAMES, H, SIZE[0], 3), np.uint8)
    for t in range(FRAMES):
        panel = np.full((H, PANEL_W, 3), 70, np.uint8)
        panel[:] += np.linspace(0, 40, PANEL_W, dtype=np.uint8)[None, :, None]
        generate.pendulum_frame(t, PENDULUM_PERIOD, 0, PANEL_W, amplitude=0.35)(panel)
        frames[t, :, :RIVER_W] = river[t]
        frames[t, :, RIVER_W:] = generate._noisy(panel, rng)
    return frames


def region_file(tmp_path, suffix: str, entries: list[dict]):
    path = tmp_path / f"regions{suffix}"
    if suffix == ".json":
        path.write_text(json.dumps({"regions": entries}))
    else:
        path.write_text("".join("[[regions]]\n" + "".join(
            f"{k} = {json.dumps(v)}\n" for k, v in e.items()) for e in entries))
    return path


# --- the region file's mode -----------------------------------------------------------------
@pytest.mark.parametrize("suffix", [".json", ".toml"])
def test_a_region_file_says_which_regions_flow(tmp_path, suffix):
    path = region_file(tmp_path, suffix, [{"polygon": LEFT, "mode": "flow"},
                                          {"polygon": RIGHT, "mode": "texture"},
                                          {"polygon": RIGHT}])
    regions = regions_from_config(str(path), SIZE)
    assert [(r.id, r.mode) for r in regions] == [(1, "flow"), (2, "texture"), (3, "texture")]
    assert regions[0].mask[:, :RIVER_W].all() and not regions[0].mask[:, RIVER_W:].any()


@pytest.mark.parametrize("mode,said", [("waterfall", '"waterfall"'), (3, "3"),
                                       ([1], "list")])
def test_a_mode_other_than_texture_or_flow_is_refused_naming_the_entry(tmp_path, mode, said):
    path = region_file(tmp_path, ".json", [{"polygon": LEFT}, {"polygon": RIGHT, "mode": mode}])
    with pytest.raises(ValueError) as info:
        regions_from_config(str(path), SIZE)
    message = str(info.value)
    assert "\n" not in message and f"{path}: regions[1]" in message
    assert '"texture" or "flow"' in message and message.endswith(said)


# --- where the clip is prepared --------------------------------------------------------------
class ArrayFrames(FrameStore):
    def __init__(self, frames):
        super().__init__((frames.shape[2], frames.shape[1]))
        self.frames = frames

    def __len__(self):
        return len(self.frames)

    def get(self, index):
        return self.frames[index]


def test_a_flow_region_where_nothing_streams_plays_as_a_texture(caplog):
    frames = composite_clip()
    left, still_bank = np.zeros((2, H, SIZE[0]), bool)
    left[:, :RIVER_W] = True
    still_bank[:12, :RIVER_W] = True  # above the river: nothing moves there
    regions = [Region(1, left, "flow"), Region(2, still_bank, "flow"),
               Region(3, ~left, "texture")]
    with caplog.at_level("WARNING"):
        plans = prepare_flows(ArrayFrames(frames), regions, FPS, "composite")
    assert list(plans) == [1]
    assert plans[1].period == 2 * FPS and plans[1].size == SIZE
    assert "clip composite: region 2 plays as a texture" in caplog.text


def test_a_finished_visitor_clip_gets_its_flow_plans(tmp_path):
    """A recording the live analysis prepares when it ends plans its flow regions as the
    catalog would, so a visitor's waterfall flows without waiting for a restart."""
    from installation.runtime.parts.live_clip import LiveAnalysisPart, LiveClip
    from installation.runtime.parts.prepare import TextureSettings
    frames = composite_clip()
    library = ClipLibrary(str(tmp_path / "library"))
    rec = Recorder(library).start("visitor", fps=FPS, size=SIZE, source="test")
    for f in frames:
        rec.write(f)
    info = rec.finish()
    regions = region_file(tmp_path, ".json", [{"polygon": LEFT, "mode": "flow"},
                                              {"polygon": RIGHT}])
    settings = TextureSettings(regions=str(regions))
    clip = LiveClip(FPS, SIZE, SIZE, settings)
    for i, f in enumerate(frames):
        clip.add(i, f)
    clip.finish(info)
    prepared = []
    part = LiveAnalysisPart(settings, SIZE, on_prepared=prepared.append)
    part.follow(clip)
    assert part.step() and prepared == [clip]
    assert list(clip.prepared.flows) == [1]  # the river's region; the pendulum's is a texture


# --- a gallery playing a flow region beside a texture region --------------------------------
class Script:
    """Drives and records a running gallery from its on_frame hook: frames of the river clip
    unsteered, then with the stick held down, then a clip change, then the end. The script is
    the controller: it takes the place of the gallery's steering mapper."""

    def __init__(self, clip_ids):
        self.clip_ids = clip_ids
        self.stick, self.events = Steering(), ()
        self.first = None  # the show measured
        self.unsteered, self.steered, self.shown = [], [], []
        self.old_flows = []  # the first show's FlowRegions, taken when the clip changes
        self.after_fade = None  # the shows whose flows ran once the change's fade was over

    def steering(self, _state) -> Steering:
        events, self.events = self.events, ()
        return replace(self.stick, events=events)

    def __call__(self, g) -> None:
        g.parts.mapper.update = self.steering
        show = g.show
        if show is None or show.clip_id not in self.clip_ids:
            return
        if self.first is None and g.fade is None and show.flowing:
            self.first = show
        if show is not self.first:
            if g.fade is None and self.after_fade is None:
                self.after_fade = [(r.show, dict(r.show.flowing)) for r in g.flows.running]
                g.stop_requested.set()
            return
        picture = g.parts.renderer.read()
        if len(self.unsteered) < UNSTEERED:
            self.unsteered.append(picture)
            self.shown.append(list(show.shown))
            if len(self.unsteered) == UNSTEERED:
                self.stick = Steering(vector=(0.0, 1.0))  # down the picture, from now on
        elif len(self.steered) < STEERED + 1:  # the first comes before the stick is read
            self.steered.append(picture)
        elif not self.old_flows and len(g.parts.catalog.ready()) == 2:
            self.old_flows = [f for r in g.flows.running if r.show is show
                              for f in r.regions.values()]
            self.stick, self.events = Steering(), ("next_clip",)


@pytest.fixture(scope="module")
def played(tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("flow_regions")
    frames = composite_clip()
    camera = tmp_path / "camera.mkv"
    flow_clip.write_clip(frames, camera, FPS)
    library = ClipLibrary(str(tmp_path / "library"))
    for name in ("river-a", "river-b"):
        rec = Recorder(library).start(name, fps=FPS, size=SIZE, source="test")
        for f in frames:
            rec.write(f)
        rec.finish()
    regions = region_file(tmp_path, ".json", [{"polygon": LEFT, "mode": "flow"},
                                              {"polygon": RIGHT}])
    cfg = gallery_config(
        tmp_path, f"replay:{camera}", recording='seconds = 4\ntrigger = "button"',
        display=f'output = "video"\nsize = [{SIZE[0]}, {SIZE[1]}]\npath = '
                f'"{tmp_path / "out.avi"}"',
        attract="clip_seconds = 600\ncrossfade_seconds = 0.2\nidle_seconds = 600",
        texture=f'regions = "{regions}"\nfeather = 0')
    script = Script({"river-a", "river-b"})
    # a bound, not a wait: the script stops the gallery once the clip change is seen (the
    # two library clips are prepared by then: over 90 s at a load of 9 on two cores)
    gallery = Gallery(cfg, seconds=400.0, pace=False, camera_pace=True, on_frame=script)
    assert gallery.run() == 0
    clip = FileFrames(library.video_path(script.first.clip_id), SIZE)
    decoded = np.stack([clip.get(i) for i in range(len(clip))])
    clip.close()
    return script, decoded, gallery


def test_the_flow_region_streams_as_the_river_did_without_pops(played):
    script, clip, _ = played
    assert script.first is not None, "the flow region never ran"
    plan = script.first.flow_plans[1]
    assert not plan.mask[:, RIVER_W:].any()  # it flows inside its own region only
    river = eroded(plan.mask)
    out = np.stack(script.unsteered)
    want, got = motion(clip, plan.mask), motion(out, plan.mask)
    assert abs(got["speed"] / want["speed"] - 1) <= LIMITS["speed"], (got, want)
    assert angle_between(got["direction_deg"], want["direction_deg"]) <= \
        LIMITS["direction_deg"], (got, want)
    step = steps(out, river)
    assert step.max() <= LIMITS["step"] * float(np.median(steps(clip, river))), step
    assert step.min() > 0.5  # it streams on every frame: nothing freezes
    # where the region does not flow (the banks) it shows the clip's still picture
    banks = ~cv2.dilate(plan.mask.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool)
    banks[:, RIVER_W - 4:] = False
    diff = np.abs(out[:, banks].astype(int) - plan.background[banks].astype(int))
    assert diff.mean() < 2.0, diff.mean()


def test_the_texture_region_beside_it_jumps(played):
    script, clip, _ = played
    shown = np.array(script.shown)  # [still, flow region's track, texture region's track]
    texture = shown[:, 2]
    assert (np.diff(texture) != 1).any(), "the texture region never jumped"
    inside = np.zeros((H, SIZE[0]), bool)
    inside[2:-2, RIVER_W + 2:-2] = True
    for picture, index in zip(script.unsteered, texture):  # it shows the frame it says
        diff = np.abs(picture[inside].astype(int) - clip[index][inside].astype(int))
        assert diff.mean() < 2.0, (index, diff.mean())


def test_the_stick_bends_the_flow(played):
    script, clip, _ = played
    plan = script.first.flow_plans[1]
    before = motion(np.stack(script.unsteered), plan.mask)
    bent = motion(np.stack(script.steered[1:]), plan.mask)
    assert angle_between(bent["direction_deg"], 90.0) <= 25.0, bent  # down, as pushed
    assert angle_between(bent["direction_deg"], before["direction_deg"]) >= 60.0


def test_a_clip_change_and_the_shutdown_release_the_flows(played):
    script, _, gallery = played
    assert script.old_flows, "the clip never changed"
    for flow in script.old_flows:
        assert flow.gl._resources == [] and flow._worker._shutdown
    assert not script.first.flowing
    (new, flowing), = script.after_fade  # the new show's flows alone run after the fade
    assert new is not script.first and new.clip_id != script.first.clip_id and flowing
    assert gallery.flows.running == [] and not new.flowing  # released at the end
