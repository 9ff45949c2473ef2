"""What a visitor sees go wrong in a 3D portrait seen from the side, as numbers.

A portrait is measured on a picture drawn with the subject painted one flat colour and the
rest another (:func:`painted`, by the matte's alpha; :func:`silhouette` tells them apart in
what was drawn), and on the real picture for the void:

- **raggedness**: the subject's perimeter (its outline followed to within a pixel) squared over
  its area, against the same of the matte at the front view. A sawtoothed outline is longer
  for the same area; a clean one seen from 30 degrees stays within a few percent of the front
  view's (a shape turned away only narrows, which changes perimeter squared over area little);
- **specks**: pieces of the subject detached from its main body (8-connected components apart
  from the largest, of any size, more than a pixel away): stereo's outliers drawn where they
  measured;
- **hard black**: the share of the frame left at the clear colour, where nothing was drawn.

Pure numpy and OpenCV, no GL: the benchmark and the tests read pictures the renderer made.
"""
from __future__ import annotations

import cv2
import numpy as np

BLACK_LEVEL = 8  # a pixel whose every channel is below this is the void
SUBJECT, OTHER = (0, 0, 255), (255, 0, 0)  # BGR: the subject red, the rest blue


def painted(alpha: np.ndarray) -> np.ndarray:
    """A BGR picture of the matte: :data:`SUBJECT` blended over :data:`OTHER` by ``alpha``
    (uint8, 255 = subject), to be drawn in place of the frame's colour."""
    a = (alpha.astype(np.float32) / 255.0)[..., None]
    return np.rint(a * np.array(SUBJECT) + (1.0 - a) * np.array(OTHER)).astype(np.uint8)


def silhouette(image: np.ndarray, subject: tuple[int, int, int] = SUBJECT,
               other: tuple[int, int, int] = OTHER) -> np.ndarray:
    """Pixels of a BGR ``image`` nearer the ``subject`` colour than the ``other`` (and not the
    void): the subject as drawn, its anti-aliased edge cut half way."""
    pixels = image.astype(np.int32)
    near = ((pixels - np.array(subject)) ** 2).sum(axis=2)
    far = ((pixels - np.array(other)) ** 2).sum(axis=2)
    return (near < far) & ~void(image)


def void(image: np.ndarray) -> np.ndarray:
    return image.max(axis=2) < BLACK_LEVEL


def hard_black(image: np.ndarray) -> float:
    """The share of the frame where nothing was drawn."""
    return float(void(image).mean())


def _components(mask: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8),
                                                               connectivity=8)
    return count, labels, stats[:, cv2.CC_STAT_AREA]


def specks(mask: np.ndarray) -> int:
    """Pieces of ``mask`` more than a pixel away from its largest and from each other (a
    half-tone pixel of an anti-aliased edge, cut by the threshold, is no speck)."""
    grown = cv2.dilate(mask.astype(np.uint8), np.ones((3, 3), np.uint8))
    return max(0, _components(grown)[0] - 2)


def shape_factor(mask: np.ndarray) -> float:
    """Perimeter squared over area of the largest piece of ``mask`` (its holes' edges count
    in the perimeter); 4 pi for a disc, more the more ragged."""
    count, labels, areas = _components(mask)
    if count < 2:
        raise ValueError("the mask is empty: there is no subject to measure")
    main = (labels == 1 + int(np.argmax(areas[1:]))).astype(np.uint8)
    contours, _ = cv2.findContours(main, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    # the outline within a pixel: a picture's staircase is no raggedness, a mesh cell's tooth is
    perimeter = sum(cv2.arcLength(cv2.approxPolyDP(c, 1.0, True), True) for c in contours)
    return perimeter ** 2 / float(main.sum())


def raggedness(mask: np.ndarray, matte: np.ndarray) -> float:
    """``mask``'s shape factor against the ``matte``'s (over 127 = subject) at the front view:
    1 is as clean an outline as the matte's."""
    return shape_factor(mask) / shape_factor(matte > 127)


def view_measures(drawn_painted: np.ndarray, drawn: np.ndarray, matte: np.ndarray) -> dict:
    """The three measures of one view: ``drawn_painted`` is the view drawn from
    :func:`painted`, ``drawn`` the same view of the real picture, ``matte`` the front view's."""
    mask = silhouette(drawn_painted)
    return dict(raggedness=raggedness(mask, matte), specks=specks(mask),
                black=hard_black(drawn))
