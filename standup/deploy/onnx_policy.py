"""An exported policy behind onnxruntime: ``OnnxPolicy(path)(obs) -> action`` (numpy in, numpy out)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

try:
    import onnxruntime as ort
except ImportError as e:  # a clear message instead of a bare ModuleNotFoundError deep in a tool
    raise ImportError("running an exported policy needs onnxruntime: pip install 'standup[export]'") from e


class OnnxPolicy:
    def __init__(self, path: str | Path, input_name: str = "obs", output_name: str = "actions"):
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1  # one small MLP per step: threads cost more than they give
        opts.inter_op_num_threads = 1
        self.session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        inp = self.session.get_inputs()[0]
        if inp.name != input_name:
            raise ValueError(f"{path}: input is named {inp.name!r}, policy.json says {input_name!r}")
        self.input_name, self.output_name, self.input_shape = input_name, output_name, list(inp.shape)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, dtype=np.float32).reshape(self.input_shape)
        return self.session.run([self.output_name], {self.input_name: x})[0][0].astype(np.float64)
