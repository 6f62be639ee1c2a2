"""What a new user tries first: an extract made with the default (paper) grid scored by a lite-grid model.

One owner (skyeye_core.labels.gt_reduction) puts the paper-grid BEV GT on the model's grid by a 2x2 majority
(unknown cells do not vote, ties to the lowest id, an all-unknown block stays unknown); evaluate, extract and replay
use it and say so in one line; IPM is scored on the same (model) cells. Known answers built block by block.
"""

import json
from dataclasses import replace

import numpy as np
import pytest

from skyeye_core.classes import fv_id
from skyeye_core.data import ArrayFrame, write_extract
from skyeye_core.errors import InputError
from skyeye_core.evaluate import evaluate, ipm_bev
from skyeye_core.evaluate.bev_metrics import BevMetrics
from skyeye_core.geometry import LITE_GRID, PAPER_GRID, R_BASE_CAM_OPTICAL, R_CAM_OCCGRID, make_K, make_T
from skyeye_core.labels import gt_reduction
from skyeye_ros.cli import main

W, H = 176, 48
K = make_K(80.0, 80.0, 88.0, 24.0)
T_BASE_CAM = make_T(R_BASE_CAM_OPTICAL, [0.0, 0.0, 1.6])


def paper_gt_with_known_reduction(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(paper-grid GT (704, 768), its known 2x2 reduction (352, 384)); block types: 4 equal, 3 + 1 other, a 2-2 tie
    (the lower id wins), 1 id + 3 unknown (unknown does not vote), 4 unknown (stays unknown)."""
    rng = np.random.default_rng(seed)
    z, x = LITE_GRID.bev_shape_zx
    lo = rng.integers(0, 7, (z, x))  # the answer of a block, 0..6
    hi = lo + rng.integers(1, 8 - lo)  # another id, > lo, <= 7
    kind = rng.integers(0, 5, (z, x))
    tl, tr, bl, br = (np.copy(lo) for _ in range(4))
    tr = np.where(kind == 1, hi, tr)  # 3 + 1
    bl = np.where(kind == 2, hi, bl)
    br = np.where(kind == 2, hi, br)  # tie 2-2 with hi on the anti-diagonal-ish pair
    tr, bl, br = (np.where(kind == 3, 255, a) for a in (tr, bl, br))  # 1 + 3 unknown
    tl, tr, bl, br = (np.where(kind == 4, 255, a) for a in (tl, tr, bl, br))  # all unknown
    gt = np.empty(PAPER_GRID.bev_shape_zx, np.uint8)
    gt[0::2, 0::2], gt[0::2, 1::2], gt[1::2, 0::2], gt[1::2, 1::2] = tl, tr, bl, br
    return gt, np.where(kind == 4, 255, lo).astype(np.uint8)


def test_reduction_known_answers_ties_and_unknown():
    red = gt_reduction(PAPER_GRID, LITE_GRID)
    assert red.factor == 2 and red.applied
    gt, want = paper_gt_with_known_reduction(0)
    np.testing.assert_array_equal(red(gt), want)
    block = np.array([[5, 3, 255, 255, 255, 255, 1, 1], [3, 5, 255, 4, 255, 255, 1, 6]], np.uint8)
    small = replace(PAPER_GRID, num_x=8, num_z=2, bev_subdiv=1)
    np.testing.assert_array_equal(gt_reduction(small, replace(small, voxel_m=2 * small.voxel_m, num_x=4, num_z=1))(block),
                                  [[3, 4, 255, 1]])
    assert "2x2 majority" in red.notice("x") and red.notice("x").count("\n") == 0
    same = gt_reduction(LITE_GRID, LITE_GRID)
    assert same.factor == 1 and same.notice() == "" and same(want) is want


def test_grids_that_are_no_exact_coarsening_are_refused():
    with pytest.raises(InputError, match="expected the model's grid or one exactly an integer number of times finer"):
        gt_reduction(LITE_GRID, PAPER_GRID)  # a finer model grid
    shifted = replace(LITE_GRID, z_min_m=LITE_GRID.z_min_m + 0.5)
    with pytest.raises(InputError, match=r"^evaluate: the GT's BEV grid 704x768"):
        gt_reduction(PAPER_GRID, shifted, where="evaluate")
    three = replace(PAPER_GRID, voxel_m=3 * PAPER_GRID.voxel_m, num_x=32, num_z=88 // 3)  # 88 not divisible by 3
    with pytest.raises(InputError):
        gt_reduction(PAPER_GRID, three)
    ok = replace(PAPER_GRID, num_z=87)
    assert gt_reduction(ok, replace(ok, voxel_m=3 * ok.voxel_m, num_x=32, num_z=29)).factor == 3


def _fv() -> np.ndarray:
    fv = np.full((H, W), fv_id("sky"), np.uint8)
    fv[24:] = fv_id("road")
    fv[30:, :50] = fv_id("sidewalk")
    return fv


@pytest.fixture(scope="module")
def paper_extract(tmp_path_factory):
    """Two frames on the default (paper) grid, GT with a known 2x2 reduction."""
    rng = np.random.default_rng(1)
    frames, answers = [], []
    for i in range(2):
        gt, want = paper_gt_with_known_reduction(10 + i)
        answers.append(want)
        frames.append(ArrayFrame(stamp_ns=i * 100_000_000, T_odom_cam=make_T(np.eye(3), [0.0, 0.0, float(i)]),
                                 rgb=rng.integers(0, 255, (H, W, 3), np.uint8), fv_labels=_fv(), bev_gt=gt))
    return write_extract(tmp_path_factory.mktemp("paper") / "ex", K, T_BASE_CAM, frames), answers


class LiteTable:
    """Lite-grid model double: frame k -> a fixed lite map (looked up by call order)."""

    name, grid, image_wh = "lite-double", LITE_GRID, None

    def __init__(self, maps):
        self.maps, self.k = list(maps), 0

    def predict(self, image_rgb, K):
        self.k += 1
        return self.maps[self.k - 1]


def test_evaluate_scores_a_paper_extract_with_a_lite_model_and_says_so(paper_extract, capsys):
    ex, answers = paper_extract
    res = evaluate(LiteTable(answers), ex, baseline="ipm")
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("notice: skyeye evaluate: ") and "2x2 majority" in err[0]
    m = res["metrics"]
    assert res["extracts"][0]["gt_reduction"] == 2 and m["frames"] == 2
    assert m["cells"] == sum(int((a != 255).sum()) for a in answers)  # every known lite cell, once
    assert m["miou_present"] == pytest.approx(100.0, abs=1e-6)  # the model predicts exactly the 2x2 majority
    # the higher id of each tie instead: exactly those cells are wrong
    wrong = []
    for i, a in enumerate(answers):
        gt, _ = paper_gt_with_known_reduction(10 + i)
        w = a.copy()
        tie = (gt[0::2, 0::2] == gt[0::2, 1::2]) & (gt[1::2, 0::2] == gt[1::2, 1::2]) & (gt[0::2, 0::2] != gt[1::2, 0::2]) \
            & (gt[1::2, 0::2] != 255)
        w[tie] = gt[1::2, 0::2][tie]
        wrong.append(w)
    m2 = evaluate(LiteTable(wrong), ex)["metrics"]
    ref = BevMetrics()
    for a, w in zip(answers, wrong):
        ref.update(w, a)
    assert m2["miou"] == pytest.approx(ref.result()["miou"]) and m2["miou"] < 100.0
    # IPM on the same (lite) cells: the same count, and the score of a lite-grid projection against the reduced GT
    ipm = res["baselines"]["ipm"]
    assert ipm["cells"] == m["cells"]
    ref_ipm = BevMetrics()
    for a in answers:
        ref_ipm.update(ipm_bev(_fv(), K, T_BASE_CAM, LITE_GRID), a)
    assert ipm["miou"] == pytest.approx(ref_ipm.result()["miou"])


def test_cli_scores_a_default_grid_extract_with_a_lite_checkpoint(paper_extract, tmp_path, capsys):
    """``skyeye evaluate MODEL X``: a random-init lite-grid network (tiny encoder) on the paper-grid extract."""
    import torch

    from skyeye_core.model.checkpoint import save_checkpoint
    from skyeye_core.model.config import profile_from_dict
    from skyeye_core.model.skyeye import SkyEyeNet
    from tests.core.train.train_fixtures import TINY_PROFILE

    ex, answers = paper_extract
    torch.manual_seed(0)
    net = SkyEyeNet(profile_from_dict(dict(TINY_PROFILE, grid=LITE_GRID.to_dict()), "test profile"))
    ckpt = save_checkpoint(tmp_path / "lite.pt", net)
    js = tmp_path / "r.json"
    assert main(["evaluate", str(ckpt), str(ex), "--json", str(js), "--no-progress", "--threads", "1",
                 "--max-frames", "1"]) == 0
    cap = capsys.readouterr()
    assert [ln for ln in cap.err.splitlines() if ln.startswith("notice:")] and "2x2 majority" in cap.err
    res = json.loads(js.read_text())
    assert res["extracts"][0]["gt_reduction"] == 2 and res["frames"] == 1
    assert res["metrics"]["cells"] == int((answers[0] != 255).sum())


def test_extract_and_replay_reduce_paper_gt_by_the_same_rule(capsys):
    from skyeye_ros.extract.bev import bev_to_grid
    from skyeye_ros.replay import gt as replay_gt

    gt, want = paper_gt_with_known_reduction(3)
    T = np.eye(4)
    T[:3, :3] = R_CAM_OCCGRID
    z, x = PAPER_GRID.bev_shape_zx
    info = {"T_frame_occgrid": T, "width": z, "height": x, "resolution": PAPER_GRID.bev_cell_m}
    np.testing.assert_array_equal(bev_to_grid(gt, info, LITE_GRID), want)
    replay_gt._NOTIFIED.clear()
    np.testing.assert_array_equal(replay_gt.gt_on_grid(gt, info, LITE_GRID), want)
    np.testing.assert_array_equal(replay_gt.gt_on_grid(gt, info, LITE_GRID), want)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("notice: replay: ")  # once per process, not per frame
    with pytest.raises(InputError, match="bev_gt: the GT's BEV grid 352x384"):
        bev_to_grid(want, {**info, "width": LITE_GRID.bev_shape_zx[0], "height": LITE_GRID.bev_shape_zx[1],
                           "resolution": LITE_GRID.bev_cell_m}, PAPER_GRID)
