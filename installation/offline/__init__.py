"""The offline renderer (``installation synth``): a texture's players run for N frames
(``synth``), written as SEQ.json and drawn to a video file through the one renderer
(``render_video``)."""
