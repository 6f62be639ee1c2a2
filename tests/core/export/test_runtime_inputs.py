"""OnnxBevModel refuses what the exported graph cannot honour, with one-line errors."""

import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper

from skyeye_core.errors import InputError
from skyeye_core.export import METADATA_KEY, ModelMetadata, OnnxBevModel
from skyeye_core.geometry import GridSpec, make_K

GRID = GridSpec(x_min_m=-2.0, y_min_m=-1.0, z_min_m=0.0, voxel_m=1.0, num_x=4, num_y=2, num_z=3, bev_subdiv=1)


def _constant_model(path):
    """A contract-conforming graph whose outputs ignore the inputs: classes = 2, confidence = 0.5."""
    z, x = GRID.bev_shape_zx
    nodes = [
        helper.make_node("Constant", [], ["bev_classes"],
                         value=helper.make_tensor("c", TensorProto.UINT8, [1, z, x], [2] * (z * x))),
        helper.make_node("Constant", [], ["bev_confidence"],
                         value=helper.make_tensor("f", TensorProto.FLOAT, [1, z, x], [0.5] * (z * x))),
    ]
    graph = helper.make_graph(
        nodes, "const",
        [helper.make_tensor_value_info("image", TensorProto.UINT8, [1, "H", "W", 3]),
         helper.make_tensor_value_info("intrinsics", TensorProto.FLOAT, [1, 3, 3])],
        [helper.make_tensor_value_info("bev_classes", TensorProto.UINT8, [1, z, x]),
         helper.make_tensor_value_info("bev_confidence", TensorProto.FLOAT, [1, z, x])],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 9
    helper.set_model_props(model, {METADATA_KEY: ModelMetadata(grid=GRID).to_json()})
    onnx.save(model, path)
    return path


def test_runs_and_reads_metadata(tmp_path):
    m = OnnxBevModel(_constant_model(tmp_path / "m.onnx"))
    assert m.metadata.grid == GRID
    out = m.run(np.zeros((8, 16, 3), np.uint8), make_K(10, 10, 8, 4))
    assert out.classes.shape == GRID.bev_shape_zx and np.all(out.classes == 2)
    assert np.allclose(out.confidence, 0.5)


@pytest.mark.parametrize("K, match", [
    (np.array([[10, 1.0, 8], [0, 10, 4], [0, 0, 1]]), "skew"),
    (make_K(0, 10, 8, 4), "fx, fy > 0"),
    (np.full((3, 3), np.nan), "finite"),
])
def test_bad_intrinsics_are_rejected(tmp_path, K, match):
    m = OnnxBevModel(_constant_model(tmp_path / "m.onnx"))
    with pytest.raises(InputError, match=match):
        m.run(np.zeros((8, 16, 3), np.uint8), K)


def test_bad_image_and_non_skyeye_file(tmp_path):
    m = OnnxBevModel(_constant_model(tmp_path / "m.onnx"))
    with pytest.raises(InputError, match="uint8"):
        m.run(np.zeros((8, 16, 3), np.float32), make_K(10, 10, 8, 4))
    bare = onnx.load(tmp_path / "m.onnx")
    del bare.metadata_props[:]
    onnx.save(bare, tmp_path / "bare.onnx")
    with pytest.raises(InputError, match="not a SkyEye export"):
        OnnxBevModel(tmp_path / "bare.onnx")
    with pytest.raises(InputError, match="file not found"):
        OnnxBevModel(tmp_path / "missing.onnx")
