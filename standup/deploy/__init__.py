"""Taking a policy out of the trainer: export (ONNX + TorchScript + policy.json) and sim-to-sim in plain MuJoCo.

``export`` needs torch; ``spec``, ``observation``, ``onnx_policy`` and ``sim2sim`` need only numpy,
MuJoCo and onnxruntime (what a robot-side runtime has). Nothing is imported here.
"""
