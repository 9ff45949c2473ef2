"""The video-texture method (Schödl, Szeliski, Salesin, Essa, SIGGRAPH 2000) in pure numpy.

No device, GL or file I/O here: every function takes and returns arrays, so the method can be
tested on arrays alone. The stages, in order:

features -> distances -> dynamics filter -> transition cost -> future cost -> probabilities
-> pruning -> (random play | video loops), with the user-control terms (target range,
direction) entering as extra costs before the future-cost step.
"""
