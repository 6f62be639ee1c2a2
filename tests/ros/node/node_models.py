"""Tiny known-answer SkyEye ONNX models for the node tests and the node benchmark.

Graph contract (DESIGN.md section 4): inputs ``image`` uint8 ``(1, H, W, 3)`` (dynamic H, W) and
``intrinsics`` float32 ``(1, 3, 3)``; outputs ``bev_classes`` uint8 ``(1, Z, X)`` and
``bev_confidence`` float32 ``(1, Z, X)`` in the tensor view (z = 0 nearest the camera,
x = 0 at the left edge). ``metadata_props['skyeye']`` holds :class:`ModelMetadata` JSON.

The classes output is a constant pattern: every cell ``road`` (0) except

* :data:`MARK_ZX` (far forward, left): class :data:`MARK_CLASS` (``car``);
* :data:`UNKNOWN_ZX` (near, right): 255, which the node must publish as unknown (-1).

The confidence is either the constant 0.9 or ``fx / 1000`` where ``fx`` is the intrinsics input
(``confidence="fx"``), which lets a test see the intrinsics the node really fed the model.
``slow_matmuls`` chains that many 512x512 MatMuls that depend on the image (so nothing folds),
to make a model that takes a known time (see :func:`make_slow_model`).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from skyeye_core.classes import BEV_CLASSES
from skyeye_core.export.metadata import METADATA_KEY, ModelMetadata
from skyeye_core.geometry import GridSpec

# 6 x 10 voxels of 0.5 m, 2 BEV cells per voxel: BEV (Z, X) = (20, 12) cells of 0.25 m,
# x in [-1.5, 1.5) m, z in [1, 6) m. Asymmetric on purpose.
TEST_GRID = GridSpec(x_min_m=-1.5, y_min_m=-2.0, z_min_m=1.0, voxel_m=0.5, num_x=6, num_y=5, num_z=10, bev_subdiv=2)
TEST_IMAGE_WH = (64, 32)
MARK_CLASS = BEV_CLASSES.index("car")
MARK_ZX = (TEST_GRID.bev_shape_zx[0] - 3, 1)  # far forward, second column from the left
UNKNOWN_ZX = (2, TEST_GRID.bev_shape_zx[1] - 2)  # near, right
OPSET = 17


def known_classes(grid: GridSpec = TEST_GRID) -> np.ndarray:
    """The constant class pattern uint8 (Z, X) in the tensor view."""
    z, x = grid.bev_shape_zx
    classes = np.zeros((z, x), np.uint8)
    classes[MARK_ZX] = MARK_CLASS
    classes[UNKNOWN_ZX] = 255
    return classes


def make_known_model(
    path: str | Path,
    grid: GridSpec = TEST_GRID,
    image_wh: tuple[int, int] = TEST_IMAGE_WH,
    *,
    confidence: str = "const",
    slow_matmuls: int = 0,
    with_metadata: bool = True,
    camera_height_m: float = 1.5,
) -> Path:
    """Write a known-answer SkyEye ONNX model to ``path`` and return the path."""
    z, x = grid.bev_shape_zx
    classes = known_classes(grid)[None]
    inits = [
        numpy_helper.from_array(classes, "classes_const"),
        numpy_helper.from_array(np.full((1, z, x), 0.9, np.float32), "conf_const"),
        numpy_helper.from_array(np.ones((1, z, x), np.float32), "ones"),
        numpy_helper.from_array(np.array([9], np.int64), "flat9"),
        numpy_helper.from_array(np.array(0, np.int64), "idx0"),
        numpy_helper.from_array(np.array(1000.0, np.float32), "k1000"),
        numpy_helper.from_array(np.array(0.0, np.float32), "zero"),
    ]
    nodes = [helper.make_node("Identity", ["classes_const"], ["bev_classes"])]
    if confidence == "const":
        conf = "conf_const"
    elif confidence == "fx":
        nodes += [
            helper.make_node("Reshape", ["intrinsics", "flat9"], ["k_flat"]),
            helper.make_node("Gather", ["k_flat", "idx0"], ["fx"], axis=0),
            helper.make_node("Div", ["fx", "k1000"], ["fx_scaled"]),
            helper.make_node("Mul", ["ones", "fx_scaled"], ["conf_fx"]),
        ]
        conf = "conf_fx"
    else:
        raise ValueError(f"confidence must be 'const' or 'fx', got {confidence!r}")
    if slow_matmuls > 0:
        rng = np.random.default_rng(0)
        w, _ = np.linalg.qr(rng.standard_normal((512, 512)))
        inits.append(numpy_helper.from_array(w.astype(np.float32), "w_orth"))
        nodes += [
            helper.make_node("Cast", ["image"], ["image_f"], to=TensorProto.FLOAT),
            helper.make_node("ReduceMax", ["image_f"], ["image_max"], keepdims=0),
            helper.make_node("Mul", ["image_max", "zero"], ["image_zero"]),
            helper.make_node("Add", ["w_orth", "image_zero"], ["m0"]),
        ]
        for i in range(slow_matmuls):
            nodes.append(helper.make_node("MatMul", [f"m{i}", "w_orth"], [f"m{i + 1}"]))
        nodes += [
            helper.make_node("ReduceSum", [f"m{slow_matmuls}"], ["m_sum"], keepdims=0),
            helper.make_node("Mul", ["m_sum", "zero"], ["m_zero"]),
            helper.make_node("Add", [conf, "m_zero"], ["bev_confidence"]),
        ]
    else:
        nodes.append(helper.make_node("Identity", [conf], ["bev_confidence"]))
    used = {name for node in nodes for name in node.input}
    inits = [t for t in inits if t.name in used]  # no unused initialisers (onnxruntime warns)
    graph = helper.make_graph(
        nodes,
        "skyeye_known_answer",
        [
            helper.make_tensor_value_info("image", TensorProto.UINT8, [1, "H", "W", 3]),
            helper.make_tensor_value_info("intrinsics", TensorProto.FLOAT, [1, 3, 3]),
        ],
        [
            helper.make_tensor_value_info("bev_classes", TensorProto.UINT8, [1, z, x]),
            helper.make_tensor_value_info("bev_confidence", TensorProto.FLOAT, [1, z, x]),
        ],
        initializer=inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)], producer_name="skyeye-tests")
    model.ir_version = 9
    if with_metadata:
        meta = ModelMetadata(grid=grid, image_wh=tuple(image_wh), profile="test", camera_height_m=camera_height_m)
        helper.set_model_props(model, {METADATA_KEY: meta.to_json()})
    onnx.checker.check_model(model)
    path = Path(path)
    onnx.save(model, str(path))
    return path


def make_slow_model(path: str | Path, target_ms: float = 100.0, **kwargs) -> tuple[Path, float]:
    """A known-answer model that takes about ``target_ms`` per run on one thread here.

    Calibrates the MatMul count on this machine. Returns ``(path, measured_ms)``.
    """
    from skyeye_core.export.runtime import OnnxBevModel

    def time_model(n: int) -> float:
        make_known_model(path, slow_matmuls=n, **kwargs)
        model = OnnxBevModel(path, num_threads=1, prefer_gpu=False)
        wh = kwargs.get("image_wh", TEST_IMAGE_WH)
        img = np.zeros((wh[1], wh[0], 3), np.uint8)
        K = np.eye(3)
        model.run(img, K)
        best = float("inf")
        for _ in range(4):  # the fastest run: least disturbed by other load on the machine
            t0 = time.perf_counter()
            model.run(img, K)
            best = min(best, time.perf_counter() - t0)
        return best * 1000.0

    probe = 8
    ms = time_model(probe)
    n = max(1, int(round(probe * target_ms / max(ms, 1e-3))))
    return Path(path), time_model(n)
