"""The value object every source yields."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Frame:
    """One captured picture.

    ``index`` runs from 0 and never goes back, even across a reconnect; ``timestamp`` is
    ``time.monotonic()`` seconds at arrival (monotonic too); ``image`` is BGR uint8, HxWx3.
    """

    index: int
    timestamp: float
    image: np.ndarray
