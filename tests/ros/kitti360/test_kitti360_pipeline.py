"""The converted fixture goes through the same downstream commands as a synthetic bag: pseudolabel, evaluate."""

import numpy as np

from skyeye_core.classes import IGNORE_ID, bev_id
from skyeye_core.data import Extract
from skyeye_core.evaluate.split_eval import evaluate
from skyeye_core.pseudolabels.runner import pseudolabel
from skyeye_ros.bag import BagReader, load_topic_map


def test_pseudolabels_without_depth_then_ipm_evaluation(conv):
    fx, _, d = conv
    rep = pseudolabel(d / "ex", depth="geometric", progress=False)  # KITTI-360 has no depth images
    ex = Extract(d / "ex")
    done = [k for k in range(len(ex)) if ex.pseudolabel(k) is not None]
    assert len(done) == 6 and all(ex.frames[k].labelled for k in done)
    pl = ex.pseudolabel(done[0])
    assert set(np.unique(pl).tolist()) <= set(range(8)) | {IGNORE_ID}
    ahead = pl[100:180, 374:394]  # 7.4..13.4 m straight ahead of the camera: the road the drive is on
    assert (ahead == bev_id("road")).mean() > 0.9
    assert rep["quality"]["evaluated_frames"] == 2  # the two frames with BEV GT
    res = evaluate(None, d / "ex", baseline="ipm")
    assert res["frames"] == 2 and res["baselines"]["ipm"]["frames"] == 2


def test_topic_map_of_converted_bags_finds_every_role(conv, repo_root):
    _, _, d = conv
    tm = load_topic_map(repo_root / "msg_configs" / "kitti360.yaml")
    with BagReader([d / "bag"]) as r:
        present = tm.present_roles(r.topics)
    missing = {role for role, t in present.items() if t is None}
    assert missing == {"image_compressed", "depth_gt"}  # rgb8 bag; KITTI-360 has no depth images


def test_replay_scores_a_known_model_against_the_release_gt(conv, tmp_path):
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "node"))
    from node_models import known_classes, make_known_model

    from skyeye_core.evaluate.bev_metrics import BevMetrics
    from skyeye_core.geometry import PAPER_GRID
    from skyeye_ros.replay import replay

    fx, _, d = conv
    model = make_known_model(tmp_path / "known.onnx", grid=PAPER_GRID, image_wh=fx.size_wh, camera_height_m=1.55)
    res = replay(d / "bag", model, tmp_path / "out", video="none", log=lambda *_: None)
    want = BevMetrics()
    for f in fx.bev_frames:  # the same constant prediction against the release's GT of the two frames
        want.update(known_classes(PAPER_GRID), fx.bev_tensor[f])
    w = want.result()
    assert res.metrics["replay"]["frames_replayed"] == 8 and res.metrics["frames"] == 2
    assert abs(res.metrics["per_class"]["road"] - w["per_class"]["road"]) < 1e-6
    assert abs(res.metrics["miou"] - w["miou"]) < 1e-6
