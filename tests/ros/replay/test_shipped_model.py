"""models/skyeye_lite.onnx (the model `make demo` replays) says it is the lite profile and fits the size limit."""

from __future__ import annotations

from pathlib import Path

import pytest

from skyeye_core.classes import BEV_CLASSES
from skyeye_core.export.runtime import OnnxBevModel

SHIPPED = Path(__file__).resolve().parents[3] / "models" / "skyeye_lite.onnx"


@pytest.mark.skipif(not SHIPPED.is_file(), reason=f"{SHIPPED} not trained and committed yet (make demo-train, "
                                                   "then the lead ships it)")
def test_shipped_model_metadata_matches_the_lite_profile():
    from skyeye_core.model.config import load_profile

    cfg = load_profile("lite")
    md = OnnxBevModel(SHIPPED, num_threads=1, prefer_gpu=False).metadata
    assert md.profile == "lite"
    assert md.grid == cfg.grid
    assert tuple(md.image_wh) == tuple(cfg.image_wh)
    assert tuple(md.class_names) == BEV_CLASSES
    assert SHIPPED.stat().st_size <= 20 * 1024 * 1024, "shipped models are at most 20 MB"
