"""Physics layer: the G1 scene (robot + floor preset) and batched MuJoCo Warp worlds."""
