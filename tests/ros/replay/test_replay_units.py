"""Replay pieces with known answers: a GT-returning model scores 100, picture sizes and colours, bad input,
a bag without GT, and offline replay without rclpy."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from replay_helpers import BAG_WH, copy_bag

from skyeye_core.errors import InputError
from skyeye_core.export.metadata import ModelMetadata
from skyeye_core.export.runtime import BevResult, OnnxBevModel
from skyeye_core.geometry import LITE_GRID, tensor_to_picture
from skyeye_ros.bag import BagReader, load_topic_map
from skyeye_ros.replay import pictures as P
from skyeye_ros.replay import replay
from skyeye_ros.replay import run as replay_run
from skyeye_ros.replay.inputs import iter_frames, scan_inputs

QUIET = dict(log=lambda *_: None)


class GtModel:
    """Test double of OnnxBevModel: returns the bag's GT of each frame, in frame order."""

    def __init__(self, gts: list[np.ndarray]) -> None:
        self.metadata = ModelMetadata(grid=LITE_GRID, image_wh=BAG_WH, profile="gt-double")
        self.gts = list(gts)

    def run(self, image_rgb, K) -> BevResult:
        gt = self.gts.pop(0)
        return BevResult(classes=gt.copy(), confidence=np.ones(gt.shape, np.float32))


def _gts(bag) -> list[np.ndarray]:
    with BagReader(bag) as r:
        inp = scan_inputs(r, load_topic_map())
        return [f.bev_gt for f in iter_frames(r, inp, LITE_GRID)]


def test_a_model_that_returns_the_gt_scores_100(tiny_bag, known_lite_model, tmp_path, monkeypatch):
    gts = _gts(tiny_bag)
    assert len(gts) == 4 and all(g is not None and g.shape == LITE_GRID.bev_shape_zx for g in gts)
    monkeypatch.setattr(replay_run, "_open_model", lambda *a, **k: GtModel(gts))
    res = replay(tiny_bag, known_lite_model, tmp_path / "out", every=100, video="none", **QUIET)
    m = res.metrics
    present = [n for n, p in m["present"].items() if p]
    assert "road" in present and len(present) >= 3
    assert m["miou_present"] == pytest.approx(100.0)
    assert all(m["per_class"][n] == pytest.approx(100.0) for n in present)
    assert m["miou"] == pytest.approx(100.0 * len(present) / 8, abs=1e-3)  # absent classes count as 0


def test_error_and_comparison_maps_use_the_documented_colours():
    gt = np.array([[0, 1, 255], [2, 2, 3]], np.uint8)
    pred = np.array([[0, 2, 4], [2, 255, 3]], np.uint8)  # 255 on a known cell = wrong
    other = np.array([[1, 1, 4], [2, 2, 0]], np.uint8)
    err = P.error_map(pred, gt)
    want = np.array([[P.RIGHT, P.WRONG, P.UNKNOWN], [P.RIGHT, P.WRONG, P.RIGHT]], np.uint8)
    np.testing.assert_array_equal(err, tensor_to_picture(want))
    cmp = P.compare_map(pred, other, gt)
    want = np.array([[P.ONLY_THIS, P.ONLY_OTHER, P.UNKNOWN], [P.RIGHT, P.ONLY_OTHER, P.ONLY_THIS]], np.uint8)
    np.testing.assert_array_equal(cmp, tensor_to_picture(want))


def test_frame_sheet_size_and_panel_placement():
    rgb = np.zeros((96, 352, 3), np.uint8)
    rgb[:] = (10, 20, 30)
    pred = np.zeros((352, 384, 3), np.uint8)
    pred[0, 0] = (255, 0, 0)  # far-left cell of the picture
    panels = [P.Panel("prediction", pred), P.Panel("ground truth", np.full((352, 384, 3), 7, np.uint8)),
              P.Panel("error", np.full((352, 384, 3), 9, np.uint8))]
    sheet, layout = P.frame_sheet(rgb, panels, "frame 0")
    fh = round(96 * 1152 / 352)  # FV image scaled to the three panels' width
    assert sheet.shape == (P.TITLE_H + fh + P.TITLE_H + 352, 1152, 3)
    assert layout["fv"] == (0, P.TITLE_H, 1152, fh)
    x, y, w, h = layout["prediction"]
    assert (x, y, w, h) == (0, P.TITLE_H + fh + P.TITLE_H, 384, 352)
    assert tuple(sheet[y, x]) == (255, 0, 0) and tuple(sheet[y + 5, x + 5]) == (0, 0, 0)
    x, y, _, _ = layout["error"]
    assert x == 768 and tuple(sheet[y + 10, x + 10]) == (9, 9, 9)
    assert tuple(sheet[P.TITLE_H + 10, 10]) == (10, 20, 30)
    # a paper-grid panel (704 rows) is shrunk to PANEL_MAX_H rows
    big, lay = P.frame_sheet(rgb, [P.Panel("prediction", np.zeros((704, 768, 3), np.uint8))])
    assert lay["prediction"][2:] == (419, P.PANEL_MAX_H)  # 768 * 384 / 704 = 418.9 columns
    assert big.shape[1] == 704  # never narrower than the camera image


def test_existing_output_is_refused_unless_overwrite(tiny_bag, known_lite_model, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    with pytest.raises(InputError, match="exists already; pass --overwrite"):
        replay(tiny_bag, known_lite_model, out, **QUIET)
    assert (out / "keep.txt").exists()
    replay(tiny_bag, known_lite_model, out, overwrite=True, video="none", **QUIET)
    assert not (out / "keep.txt").exists() and (out / "metrics.json").is_file()


def test_bag_without_camera_info_is_a_clear_error(tiny_bag, tmp_path, known_lite_model):
    bag = copy_bag(tiny_bag, tmp_path / "noinfo", drop=("/camera/camera_info",))
    with pytest.raises(InputError, match=r"topic /camera/camera_info \(role camera_info.*not in bag"):
        replay(bag, known_lite_model, tmp_path / "out", **QUIET)
    assert not (tmp_path / "out").exists() and not list(tmp_path.glob(".out.*"))


def test_model_of_another_aspect_is_a_clear_error(tiny_bag, tmp_path):
    from node_models import make_known_model

    model = make_known_model(tmp_path / "square.onnx", grid=LITE_GRID, image_wh=(128, 128))
    with pytest.raises(InputError, match=r"352x96 .* model input is 128x128"):
        replay(tiny_bag, model, tmp_path / "out", **QUIET)


def test_bag_without_gt_gives_pictures_and_no_metrics(tiny_bag, tmp_path, known_lite_model, capsys):
    from skyeye_ros.cli import main

    bag = copy_bag(tiny_bag, tmp_path / "nogt", drop=("/bev/ground_truth",))
    assert main(["replay", str(bag), "--model", str(known_lite_model), "--out", str(tmp_path / "out"),
                 "--every", "1"]) == 0
    printed = capsys.readouterr().out
    assert "no metrics: the bag has no BEV ground truth on /bev/ground_truth" in printed
    out = tmp_path / "out"
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["miou"] is None and doc["replay"]["frames_replayed"] == 4
    assert not (out / "metrics.md").exists()
    assert sorted(p.name for p in (out / "frames").iterdir()) == [f"00000{i}.png" for i in range(4)]
    assert "No metrics" in (out / "index.html").read_text()


def test_cli_error_is_one_line(tmp_path, known_lite_model, capsys):
    from skyeye_ros.cli import main

    assert main(["replay", str(tmp_path / "none"), "--model", str(known_lite_model), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("skyeye replay: error:")


def test_offline_replay_never_imports_rclpy(tiny_bag, known_lite_model, tmp_path):
    code = (
        "import sys\n"
        "from skyeye_ros.replay import replay\n"
        f"replay({str(tiny_bag)!r}, {str(known_lite_model)!r}, {str(tmp_path / 'out')!r}, video='none', "
        "log=lambda *a: None)\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'sensor_msgs', 'nav_msgs', 'std_msgs'))\n"
        "print(','.join(bad))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip() == ""
    assert OnnxBevModel(known_lite_model).metadata.grid == LITE_GRID


def test_paper_gt_for_a_lite_model_takes_the_extracts_2x2_majority():
    from skyeye_core.geometry import PAPER_GRID, R_CAM_OCCGRID
    from skyeye_core.labels import downsample_labels
    from skyeye_ros.replay.gt import gt_on_grid

    T = np.eye(4)
    T[:3, :3] = R_CAM_OCCGRID
    z, x = PAPER_GRID.bev_shape_zx
    info = {"T_frame_occgrid": T, "width": z, "height": x, "resolution": PAPER_GRID.bev_cell_m}
    labels = np.random.default_rng(0).choice([0, 1, 2, 255], (z, x)).astype(np.uint8)
    out = gt_on_grid(labels, info, LITE_GRID)
    assert out.shape == LITE_GRID.bev_shape_zx
    np.testing.assert_array_equal(out, downsample_labels(labels, 2))
    # known answers: a tie goes to the lowest id, unknown never votes, an all-unknown block stays unknown
    block = np.array([[5, 3, 255, 255, 255, 255], [3, 5, 255, 4, 255, 255]], np.uint8)
    np.testing.assert_array_equal(downsample_labels(block, 2), [[3, 4, 255]])


def test_gif_frames_keep_the_class_colours_exactly(tmp_path):
    from PIL import Image

    from skyeye_core.classes import BEV_PALETTE

    vw = P.VideoWriter("gif", fps=5.0, class_rgb=BEV_PALETTE)
    frame = np.zeros((4, 10, 3), np.uint8)
    frame[0, :8] = BEV_PALETTE
    frame[1] = (255, 255, 255)
    frame[2] = (13, 200, 77)  # a camera colour: mapped to a near palette colour
    vw.add(frame)
    vw.add(frame[::-1].copy())  # identical frames would be merged by the GIF writer
    name = vw.write(tmp_path)
    gif = Image.open(tmp_path / name)
    assert gif.n_frames == 2 and gif.info["duration"] == 200
    rgb = np.asarray(gif.convert("RGB"))
    np.testing.assert_array_equal(rgb[0, :8], BEV_PALETTE)
    assert tuple(rgb[1, 0]) == (255, 255, 255) and np.abs(rgb[2, 0].astype(int) - (13, 200, 77)).max() <= 32


def test_an_extra_sink_sees_every_frame_and_adds_messages_to_the_bag(tiny_bag, known_lite_model, tmp_path):
    from skyeye_ros.bag import messages as M
    from skyeye_ros.bag import typestore
    from skyeye_ros.replay import Sink

    class Counting(Sink):
        key = "counting"
        topics = {"/bev/test_topic": M.MSGTYPE_ODOMETRY}

        def __init__(self):
            self.stamps = []
            self.pending = []

        def add(self, out):
            self.stamps.append(out.stamp_ns)
            assert out.frame.T_odom_base is not None and out.T_odom_cam is not None
            msg = M.odometry_msg(out.T_odom_cam, out.stamp_ns)
            self.pending = [("/bev/test_topic", M.MSGTYPE_ODOMETRY,
                             bytes(typestore().serialize_cdr(msg, M.MSGTYPE_ODOMETRY)))]

        def messages(self):
            return self.pending

        def finish(self, out_dir):
            return {"n": len(self.stamps)}

    sink = Counting()
    res = replay(tiny_bag, known_lite_model, tmp_path / "out", video="none", sinks=[sink], **QUIET)
    assert res.metrics["counting"] == {"n": 4} and sink.stamps == sorted(sink.stamps)
    with BagReader(res.out / "bev.mcap") as r:
        assert r.topics["/bev/test_topic"].count == 4


def test_node_parameter_file_applies_offline_as_in_the_node(tiny_bag, known_lite_model, tmp_path, repo_root):
    import yaml

    from skyeye_ros.convert import occupancy_to_bev

    doc = yaml.safe_load((repo_root / "msg_configs" / "skyeye_bev.yaml").read_text())
    doc["skyeye_bev"]["ros__parameters"]["confidence_threshold"] = 0.95  # the known model's confidence is 0.9
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump(doc))
    res = replay(tiny_bag, known_lite_model, tmp_path / "out", params_file=params, video="none", **QUIET)
    with BagReader(res.out / "bev.mcap") as r:
        grids = [occupancy_to_bev(m)[0] for _, _, _, m in r.messages(["/bev/semantic_grid"])]
    assert len(grids) == 4 and all((g == -1).all() for g in grids)  # every cell below the threshold: unknown
    assert res.metrics["miou"] == 0.0 and res.metrics["coverage"] == 0.0  # unknown on known GT = a miss


def test_compare_adds_a_row_and_comparison_maps(tiny_bag, known_lite_model, lite_model, tmp_path):
    import cv2

    res = replay(tiny_bag, known_lite_model, tmp_path / "out", compare=lite_model, every=4, video="none", **QUIET)
    m = res.metrics
    assert m["compare"]["frames"] == 4 and m["replay"]["compare_path"] == str(lite_model)
    md = (res.out / "metrics.md").read_text()
    assert "known_lite (test)" in md and "lite-random-" in md and "IPM" in md
    sheet = cv2.cvtColor(cv2.imread(str(res.out / "frames" / "000000.png")), cv2.COLOR_BGR2RGB)
    # four panels (prediction, other, GT, comparison) of 384 columns, under the camera image
    assert sheet.shape[1] == 4 * 384
    comparison = sheet[-352:, 3 * 384:]
    colours = {tuple(c) for c in comparison.reshape(-1, 3)}
    assert colours <= {P.RIGHT, P.WRONG, P.ONLY_THIS, P.ONLY_OTHER, P.UNKNOWN}
    assert P.WRONG in colours and (P.ONLY_THIS in colours or P.ONLY_OTHER in colours)


def test_mp4_video_has_the_frames_and_size(tmp_path):
    import cv2

    vw = P.VideoWriter("mp4", fps=10.0)
    for i in range(5):
        vw.add(np.full((144, 200, 3), 40 * i, np.uint8))
    assert vw.write(tmp_path) == "replay.mp4"
    cap = cv2.VideoCapture(str(tmp_path / "replay.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 5
    ok, frame = cap.read()
    assert ok and frame.shape == (144, 200, 3)
    cap.release()
