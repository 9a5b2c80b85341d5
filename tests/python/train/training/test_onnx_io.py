"""train.training.onnx_io: the export pieces every task shares."""
import numpy as np
import onnx
import onnxruntime
from onnx import TensorProto, helper, numpy_helper

from train.training.onnx_io import remove_identity_nodes


def test_remove_identity_nodes_keeps_the_graph_equivalent():
    weight = numpy_helper.from_array(np.array([2.0, 3.0], dtype=np.float32), "weight")
    nodes = [helper.make_node("Identity", ["weight"], ["weight_copy"]),
             helper.make_node("Mul", ["x", "weight_copy"], ["scaled"]),
             helper.make_node("Identity", ["scaled"], ["passed"]),
             helper.make_node("Add", ["passed", "weight"], ["summed"]),
             helper.make_node("Identity", ["summed"], ["y"])]
    graph = helper.make_graph(nodes, "g", [helper.make_tensor_value_info("x", TensorProto.FLOAT, [2])],
                              [helper.make_tensor_value_info("y", TensorProto.FLOAT, [2])], [weight])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    cleaned = remove_identity_nodes(model)
    onnx.checker.check_model(cleaned)
    assert "Identity" not in {node.op_type for node in cleaned.graph.node}
    session = onnxruntime.InferenceSession(cleaned.SerializeToString(),
                                           providers=["CPUExecutionProvider"])
    x = np.array([1.0, -1.0], dtype=np.float32)
    np.testing.assert_allclose(session.run(["y"], {"x": x})[0], x * [2, 3] + [2, 3])
