"""The real exported model (``skyeye export --random-init --profile lite``) runs in the node.

The export is cached (``lite_export.lite_model_path``, shared with the replay tests); it runs in a child
process (torch stays out of this process). Skipped until the exporter exists.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("skyeye_core.export.onnx_export")

from lite_export import CACHE_NAME, lite_model_path  # noqa: E402
from node_harness import Probe, image_msg, info_msg, stamp, stamp_ns  # noqa: E402

from skyeye_core.geometry import LITE_GRID, make_K  # noqa: E402


@pytest.fixture(scope="module")
def lite_model(request, repo_root):
    return lite_model_path(repo_root, Path(request.config.cache.mkdir(CACHE_NAME)))


def test_lite_export_serves_a_camera_frame_at_twice_its_input_size(ros, lite_model):
    ns = ros.namespace("lite")
    node = ros.bev_node(ns, {"model": str(lite_model), "num_threads": 1})
    probe = Probe(ros, ns, node.get_fully_qualified_name())
    try:
        assert node.model.metadata.profile == "lite" and node.model.metadata.grid == LITE_GRID
        probe.wait_connected()
        w, h = 1408, 384  # the paper camera size: the node resizes to 704x192 and halves K
        K = make_K(552.554, 552.554, 682.049, 238.770)
        t = stamp(7, 1)
        rgb = np.random.default_rng(0).integers(0, 255, (h, w, 3), dtype=np.uint8)
        grid = probe.request(image_msg(rgb, t), info_msg(K, (w, h), t), timeout_s=60.0, resend_s=5.0)
        assert stamp_ns(grid.header.stamp) == stamp_ns(t)
        Z, X = LITE_GRID.bev_shape_zx
        assert (grid.info.width, grid.info.height) == (Z, X) and len(grid.data) == Z * X
        assert grid.info.resolution == pytest.approx(LITE_GRID.bev_cell_m)
        cells = np.frombuffer(bytes(grid.data), np.int8)
        assert set(np.unique(cells)) <= set(range(len(node.model.metadata.class_names))) | {-1}
    finally:
        probe.destroy(ros)
        ros.remove(node)
