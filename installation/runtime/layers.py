"""What the renderer draws for a player's step: the one mapping from a :class:`Step` to a
:class:`render.RegionLayer`, shared by the live show and the offline renderer."""
from __future__ import annotations

import render
from installation.texture.player import Step

CLIP_ID = "clip"


def layer_for(step: Step, transition: str, region: int = 0,
              clip_id: str = CLIP_ID) -> render.RegionLayer:
    """What the renderer draws for one player step of one region.

    A morph warps along the flow of the pair where the step's fade began (``step.fade``), so
    the renderer computes one flow per jump and reuses it for every frame of the fade.
    """
    if step.weight <= 0.0 or step.a == step.b:
        return render.RegionLayer(region, (clip_id, step.a), None, 0.0, "cut")
    flow_pair = None
    if transition == "morph" and step.fade is not None:
        flow_pair = ((clip_id, step.fade[0]), (clip_id, step.fade[1]))
    return render.RegionLayer(region, (clip_id, step.a), (clip_id, step.b), step.weight,
                              transition, flow_pair)
