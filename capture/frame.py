"""The value object every source yields."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Frame:
    """One captured picture.

    ``index`` runs from 0 and never goes back, even across a reconnect; ``timestamp`` is
    ``time.monotonic()`` seconds at arrival (monotonic too); ``image`` is BGR uint8, HxWx3.
    ``depth``, from a source that measures it (an OAK with depth on, a clip recorded so), is
    HxW uint16 millimetres aligned to ``image`` pixel for pixel, 0 where nothing was measured;
    None otherwise.
    """

    index: int
    timestamp: float
    image: np.ndarray
    depth: np.ndarray | None = None
