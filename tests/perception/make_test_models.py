#!/usr/bin/python3
"""Writes the two tiny ONNX fixtures of the perception tests into tests/perception/data/.

They are hand-built 1x1 convolutions with chosen weights (not trained networks), small enough to
commit. Needs only python3-onnx and numpy.
"""
import os

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper


def conv_model(name, cin, cout, h, w, weight, bias, path):
    W = numpy_helper.from_array(np.array(weight, np.float32).reshape(cout, cin, 1, 1), "W")
    B = numpy_helper.from_array(np.array(bias, np.float32), "B")
    node = helper.make_node("Conv", ["input", "W", "B"], ["logits"], kernel_shape=[1, 1])
    g = helper.make_graph(
        [node], name,
        [helper.make_tensor_value_info("input", TensorProto.FLOAT, [1, cin, h, w])],
        [helper.make_tensor_value_info("logits", TensorProto.FLOAT, [1, cout, h, w])], [W, B])
    m = helper.make_model(g, opset_imports=[helper.make_opsetid("", 11)],
                          producer_name="semfuse tests")
    m.ir_version = 7
    onnx.checker.check_model(m)
    onnx.save(m, path)


if __name__ == "__main__":
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data")
    os.makedirs(out, exist_ok=True)
    # range (range, x, y, z, intensity) -> "high" = 10 z, "low" = -10 z, "nothing" = 0
    conv_model("range_z_sign", 5, 3, 8, 64,
               [[0, 0, 0, 10, 0], [0, 0, 0, -10, 0], [0, 0, 0, 0, 0]], [0, 0, 0],
               os.path.join(out, "range_z_sign.onnx"))
    # RGB -> "red" = 10 (R - B), "blue" = 10 (B - R)
    conv_model("image_red_blue", 3, 2, 32, 64, [[10, 0, -10], [-10, 0, 10]], [0, 0],
               os.path.join(out, "image_red_blue.onnx"))
