"""Known-answer tests of the confusion matrix, IoU and mIoU (skyeye-reference.md section 6)."""

import numpy as np
import pytest

from skyeye_core.evaluate.confusion import ConfusionMeter, confusion_matrix, iou_from_confusion, miou_from_confusion


def test_rows_are_gt_cols_are_prediction_and_gt_255_ignored():
    gt = np.array([[0, 0, 1, 255]], dtype=np.uint8)
    pred = np.array([[0, 1, 1, 0]], dtype=np.uint8)
    cm, missed = confusion_matrix(gt, pred, 3)
    assert cm.tolist() == [[1, 1, 0], [0, 1, 0], [0, 0, 0]]
    assert missed.tolist() == [0, 0, 0]


def test_iou_formula_and_miou_over_all_classes():
    cm = np.array([[1, 1, 0], [0, 1, 0], [0, 0, 0]])
    iou = iou_from_confusion(cm)
    # class 0: TP 1, row 2, col 1 -> 1/2; class 1: TP 1, row 1, col 2 -> 1/2; class 2 never seen -> 0
    assert iou == pytest.approx([0.5, 0.5, 0.0], abs=1e-7)
    assert miou_from_confusion(cm) == pytest.approx(1 / 3, abs=1e-7)


def test_unknown_prediction_counts_as_missed_not_in_iou_and_lowers_coverage():
    gt = np.array([0, 0, 0, 1, 255])
    pred = np.array([0, 255, 255, 1, 1])
    m = ConfusionMeter(2).update(gt, pred)
    assert m.missed.tolist() == [2, 0]
    assert m.iou() == pytest.approx([1.0, 1.0])
    assert m.coverage() == pytest.approx(2 / 4)
    strict = ConfusionMeter(2, unknown_pred_is_error=True).update(gt, pred)
    assert strict.iou() == pytest.approx([1 / 3, 1.0])


def test_meter_accumulates_and_merges():
    a = ConfusionMeter(2).update(np.array([0, 1]), np.array([0, 0]))
    b = ConfusionMeter(2).update(np.array([1]), np.array([1]))
    a.merge(b)
    assert a.cm.tolist() == [[1, 0], [1, 1]]
    d = a.to_dict(("x", "y"))
    assert d["iou"]["x"] == pytest.approx(50.0) and d["iou"]["y"] == pytest.approx(50.0)
    assert d["gt_cells"] == {"x": 1, "y": 2}


def test_valid_mask_and_shape_mismatch():
    cm, _ = confusion_matrix(np.array([0, 1]), np.array([0, 0]), 2, valid=np.array([True, False]))
    assert cm.sum() == 1
    with pytest.raises(ValueError):
        confusion_matrix(np.zeros(3), np.zeros(4), 2)


def test_miou_present_skips_classes_without_ground_truth():
    d = ConfusionMeter(3).update(np.array([0, 0, 1]), np.array([0, 0, 1])).to_dict()
    assert d["miou"] == pytest.approx(200 / 3, abs=1e-3) and d["miou_present"] == pytest.approx(100.0)
