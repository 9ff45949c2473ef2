"""The flow blend's mix of phases keeps the clip's Laplacian contrast, on generated clips: a
unit-energy mix of unrelated moments of the smoke fixture (sparse detail: puffs and their
edges) had 2-4% more contrast than the moments alone, the more the more evenly the weights
were spread, so the output rose and fell with the restarts; the mix scale measured on the clip
takes it back, and leaves Gaussian detail (a river) as it mixes, within 1%."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

import flow_clip
import smoke_clip
from installation.flow.field import moving_mask
from installation.flow.mixing import (
    coherence,
    measure_area,
    mix_scale,
    mixing_samples,
    spread_scale,
)

WEIGHTS = ((0.5, 0.5, 0.0, 0.0), (0.1, 0.45, 0.45, 0.0), (0.25, 0.25, 0.25, 0.25))


def mixed_contrast(frames: np.ndarray, mask: np.ndarray, weights, scale: float) -> float:
    """The Laplacian contrast of unit-energy mixes of 4 random moments of ``frames`` (as the
    blend mixes its phases' detail, the Laplacian being linear), times ``scale``, over the
    moments' own; the mean over 40 draws (seeded)."""
    inside = measure_area(mask)
    laplacians = np.stack([cv2.Laplacian(cv2.cvtColor(f, cv2.COLOR_BGR2GRAY).astype(
        np.float32), cv2.CV_32F)[inside] for f in frames[1::3]])  # not the calibration's
    w = np.asarray(weights)
    rng = np.random.default_rng(1)
    ratios = []
    for _ in range(40):
        pick = laplacians[rng.choice(len(laplacians), 4, replace=False)]
        mixed = np.abs(scale * (w @ pick) / np.linalg.norm(w)).mean()
        ratios.append(mixed / np.abs(pick).mean())
    return float(np.mean(ratios))


@pytest.mark.parametrize("spec", [smoke_clip.SmokeSpec(frames=90),
                                  smoke_clip.SmokeSpec(frames=90, speed=1.5, swirl=25.0,
                                                       wavelength=60.0, seed=3)],
                         ids=["smoke", "slower finer smoke"])
def test_a_mix_of_smoke_keeps_its_contrast(spec):
    smoke = smoke_clip.make_smoke(spec)
    mask = smoke_clip.smoke_mask(spec)
    samples = mixing_samples(smoke, mask, 4)
    assert mix_scale(samples, (1.0, 0.0, 0.0, 0.0)) == pytest.approx(1.0)
    raw = [mixed_contrast(smoke, mask, w, 1.0) for w in WEIGHTS]
    held = [mixed_contrast(smoke, mask, w, mix_scale(samples, w)) for w in WEIGHTS]
    assert max(raw) > 1.025, raw  # what the blend showed before: 1.03-1.04 on the fixture
    assert all(abs(r - 1) <= 0.015 for r in held), held


def test_a_mix_of_river_is_left_as_it_mixes():
    river = flow_clip.make_river(flow_clip.RiverSpec(frames=90, grain=2.0, speed=3.3))
    mask = moving_mask(river)
    samples = mixing_samples(river, mask, 4)
    for w in WEIGHTS:
        assert abs(mix_scale(samples, w) - 1) <= 0.01, w
        assert abs(mixed_contrast(river, mask, w, mix_scale(samples, w)) - 1) <= 0.015, w


def test_the_local_means_mix_is_scaled_by_what_the_moments_share():
    """Flowing smoke's moments share nothing at one place: an even mix of four is scaled by
    2 (its departure from the mean would keep a half); a still picture shares everything: a
    plain mix; a phase alone is left as it is."""
    spec = smoke_clip.SmokeSpec(frames=90)
    smoke = smoke_clip.make_smoke(spec)
    mask = smoke_clip.smoke_mask(spec)
    flowing = coherence(smoke, mask)
    still = coherence(np.repeat(smoke[:1], 90, axis=0), mask)
    assert flowing < 0.05 and still == pytest.approx(1.0)
    even = (0.25, 0.25, 0.25, 0.25)
    assert spread_scale(flowing, even) == pytest.approx(2.0, abs=0.1)
    assert spread_scale(still, even) == pytest.approx(1.0)
    assert spread_scale(flowing, (0.0, 1.0, 0.0, 0.0)) == pytest.approx(1.0)
    # a pattern that stays put under the smoke: shared in part, scaled up less
    yy, xx = np.mgrid[:spec.height, :spec.width]
    stays = (60 * np.sin(xx / 9.0) * np.cos(yy / 7.0))[None, :, :, None]
    mixed = np.clip(smoke.astype(np.float32) * 0.5 + 64 + stays, 0, 255).astype(np.uint8)
    shared = coherence(mixed, mask)
    assert 0.2 < shared < 0.95 and 1.0 < spread_scale(shared, even) < 1.8
