"""The simulation wing: what tests, benchmarks and the demo camera use to make frames with known truth.

- ``synth``: the ray-cast stereo renderer (bobbins, cones, textures, light, distortion, blur, an sRGB tone
  curve, noise, JPEG) and rendered chessboards.

The measurement core (``app.core.vision``) never imports it (a ruff banned-api rule and ``tests/test_boundaries``
hold that): what measures a frame must not know how the frame was made.
"""
