"""A region of the picture that plays on its own: an id, a hard mask at the clip's size and how
it plays (``mode``: a frame-jumping texture, or a flow that streams the clip's pixels along
their measured motion, for water and smoke that a texture would make jump)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAX_FEATHER_PX = 256.0  # soft edge of a region mask; a wider Gaussian only costs time
MODES = ("texture", "flow")


@dataclass(frozen=True)
class Region:
    id: int
    mask: np.ndarray  # bool H x W
    mode: str = "texture"  # one of MODES

    @property
    def bbox(self) -> tuple[int, int, int, int]:
        """[x, y, w, h] of the mask."""
        import cv2  # here: the CLI reads MAX_FEATHER_PX for its help, which needs no OpenCV
        x, y, w, h = cv2.boundingRect(self.mask.astype(np.uint8))
        return int(x), int(y), int(w), int(h)
