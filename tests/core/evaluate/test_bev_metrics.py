"""BevMetrics against a hand-computed confusion matrix; the Table 1 Markdown layout."""

import json
from pathlib import Path

import numpy as np
import pytest

from skyeye_core.classes import BEV_CLASSES
from skyeye_core.evaluate.bev_metrics import BevMetrics, table1_markdown
from skyeye_core.evaluate.paper import PAPER_TABLE1, PAPER_TABLE2, PAPER_TABLE3


def _two_frames() -> BevMetrics:
    m = BevMetrics()
    # frame 1 (1 x 6): GT road road road sidewalk car unknown; pred road sidewalk (none) sidewalk road car
    m.update(np.array([[0, 1, 255, 1, 0, 6]], np.uint8), np.array([[0, 0, 0, 1, 6, 255]], np.uint8))
    # frame 2 (1 x 3): GT car car road; pred car car road, but the last cell is outside `valid`
    m.update(np.array([[6, 6, 0]], np.uint8), np.array([[6, 6, 0]], np.uint8), valid=np.array([[True, True, False]]))
    return m


def test_iou_matches_hand_computed_confusion():
    r = _two_frames().result()
    cm = np.array(r["confusion"])
    # GT road: 3 cells (pred road, sidewalk, none); GT sidewalk: 1 (pred sidewalk); GT car: 1 + 2 (pred road, car, car)
    assert cm[0, 0] == 1 and cm[0, 1] == 1 and cm[1, 1] == 1 and cm[6, 0] == 1 and cm[6, 6] == 2
    assert cm.sum() == 6 and r["missed"][0] == 1
    assert r["cells"] == 7 and r["frames"] == 2
    # road: TP 1, FN 2 (sidewalk + miss), FP 1 (car -> road) -> 1/4; sidewalk: TP 1, FP 1 -> 1/2; car: TP 2, FN 1 -> 2/3
    assert r["per_class"]["road"] == pytest.approx(25.0, abs=1e-3)
    assert r["per_class"]["sidewalk"] == pytest.approx(50.0, abs=1e-3)
    assert r["per_class"]["car"] == pytest.approx(200 / 3, abs=1e-3)
    assert r["miou"] == pytest.approx((25 + 50 + 200 / 3) / 8, abs=1e-3)
    assert r["miou_present"] == pytest.approx((25 + 50 + 200 / 3) / 3, abs=1e-3)
    assert r["present"] == {n: n in ("road", "sidewalk", "car") for n in BEV_CLASSES}


def test_no_prediction_is_a_miss_and_perfect_prediction_scores_100():
    gt = np.array([[0, 1], [2, 3]], np.uint8)
    m = BevMetrics()
    m.update(np.full((2, 2), 255, np.uint8), gt)
    assert m.result()["miou_present"] == 0.0
    p = BevMetrics()
    p.update(gt.copy(), gt)
    assert p.result()["miou_present"] == pytest.approx(100.0, abs=1e-3)
    assert p.result()["per_class"]["person"] == 0.0 and not p.result()["present"]["person"]


def test_shape_mismatch_is_an_error():
    with pytest.raises(ValueError, match="same"):
        BevMetrics().update(np.zeros((2, 3), np.uint8), np.zeros((3, 2), np.uint8))


def test_merge_equals_one_accumulator():
    a, b = BevMetrics(), BevMetrics()
    gt1, gt2 = np.array([[0, 1]], np.uint8), np.array([[6, 6]], np.uint8)
    a.update(gt1, gt1)
    b.update(np.array([[6, 0]], np.uint8), gt2)
    both = BevMetrics()
    both.update(gt1, gt1)
    both.update(np.array([[6, 0]], np.uint8), gt2)
    assert a.merge(b).result() == both.result()


def test_table1_markdown_layout_marks_absent_classes():
    r = _two_frames().result()
    r["bev_gt"] = False
    md = table1_markdown({"IPM": r}, include_paper=True)
    lines = md.splitlines()
    assert lines[0].startswith("| Method | GT? | Road | Sidew.")
    ipm = next(line for line in lines if line.startswith("| IPM |"))
    assert "| no | 25.00 | 50.00 | absent |" in ipm
    assert any(line.startswith("| paper: SkyEye (KITTI-360) | no | 71.39") for line in lines)
    assert "paper:" not in table1_markdown({"IPM": r}, include_paper=False)


def test_embedded_paper_numbers_match_the_reference_json():
    ref = Path("/work/shared/reference/paper_tables.json")
    if not ref.is_file():
        pytest.skip("reference JSON not on this machine")
    d = json.loads(ref.read_text())
    for name, (gt, iou, miou) in PAPER_TABLE1.items():
        assert d["table1_kitti360"][name]["iou"] == list(iou) and d["table1_kitti360"][name]["miou"] == miou
        assert d["table1_kitti360"][name]["bev_gt"] == gt
    t2 = d["table2_label_fraction_miou"]
    assert list(PAPER_TABLE2["SkyEye"]) == t2["SkyEye"] and list(PAPER_TABLE2["epochs"]) == t2["epochs"]
    assert PAPER_TABLE3 == d["table3_explicit_ablation_miou"]
