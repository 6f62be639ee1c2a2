"""models/skyeye_lite.onnx and its int8 models/skyeye_lite_int8.onnx (the model `make demo` replays) say they are the
lite profile and fit the size limit."""

from __future__ import annotations

from pathlib import Path

import pytest

from skyeye_core.classes import BEV_CLASSES
from skyeye_core.export.runtime import OnnxBevModel

MODELS = Path(__file__).resolve().parents[3] / "models"
SHIPPED = MODELS / "skyeye_lite.onnx"


@pytest.mark.skipif(not SHIPPED.is_file(), reason=f"{SHIPPED} not trained and committed yet (make demo-train, "
                                                   "then the lead ships it)")
@pytest.mark.parametrize("name", ["skyeye_lite.onnx", "skyeye_lite_int8.onnx"])
def test_shipped_model_metadata_matches_the_lite_profile(name):
    from skyeye_core.model.config import load_profile

    cfg = load_profile("lite")
    model = MODELS / name
    md = OnnxBevModel(model, num_threads=1, prefer_gpu=False).metadata
    assert md.profile == "lite"
    assert md.grid == cfg.grid
    assert tuple(md.image_wh) == tuple(cfg.image_wh)
    assert tuple(md.class_names) == BEV_CLASSES
    assert model.stat().st_size <= 20 * 1024 * 1024, "shipped models are at most 20 MB"
