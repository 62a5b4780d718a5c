"""Running a ``.tflite`` model through LiteRT (``ai-edge-litert``, the ``mitori[detect]`` extra).

LiteRT is Google's TensorFlow Lite runtime on its own: numpy, flatbuffers and protobuf, no OpenCV (the
``mediapipe`` wheels declare ``opencv-contrib-python``, a second cv2 beside the headless one). Its CPU
kernels (XNNPACK) give the same bits run after run on one machine with one thread per model.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import numpy as np

from base.errors import ConfigError, InputError
from base.files import quiet_fd2

log = logging.getLogger(__name__)


class TfliteModel:
    """One model with float32 inputs; call it with the input array, get its outputs keyed by output name.

    Args:
        path: the ``.tflite`` file.
        threads: CPU threads for the model's kernels (1 keeps processes running side by side from competing).

    Raises:
        ConfigError: ``ai-edge-litert`` is not installed.
        FileNotFoundError, InputError: the model file is missing or not a model.
    """

    def __init__(self, path: str | os.PathLike, threads: int):
        try:
            from ai_edge_litert.interpreter import Interpreter
        except ImportError:
            raise ConfigError("the BlazePose detector needs the LiteRT runtime: pip install 'mitori[detect]' "
                              "(or pip install ai-edge-litert)") from None
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"{self.path}: model file not found")
        with quiet_fd2():      # LiteRT announces its XNNPACK delegate on file descriptor 2
            try:
                self._interpreter = Interpreter(model_path=str(self.path), num_threads=int(threads))
                self._interpreter.allocate_tensors()
            except (ValueError, RuntimeError) as exc:
                raise InputError(f"not a usable TensorFlow Lite model ({exc})", self.path) from None
        inputs = self._interpreter.get_input_details()
        self._input = inputs[0]["index"]
        self.input_shape = tuple(int(v) for v in inputs[0]["shape"])
        self._outputs = {d["name"]: d["index"] for d in self._interpreter.get_output_details()}
        self.output_shapes = {d["name"]: tuple(int(v) for v in d["shape"])
                              for d in self._interpreter.get_output_details()}

    def __call__(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Run the model on ``x`` (the input's shape, float32); returns copies of every output."""
        self._interpreter.set_tensor(self._input, np.ascontiguousarray(x, dtype=np.float32))
        self._interpreter.invoke()
        return {name: self._interpreter.get_tensor(index).copy() for name, index in self._outputs.items()}

    def output_named_by_shape(self, size: int) -> str:
        """The name of the output with ``size`` values (outputs are named ``Identity_3``; shapes say what they are)."""
        names = [n for n, s in self.output_shapes.items() if int(np.prod(s)) == size]
        if len(names) != 1:
            raise InputError(f"expected one output of {size} values, found {self.output_shapes}", self.path)
        return names[0]
