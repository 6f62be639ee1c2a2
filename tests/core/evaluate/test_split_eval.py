"""skyeye evaluate on a tiny extract: a GT-echoing model double scores 100, IPM on its own projection scores 100,
errors name the command, and the CLI writes JSON + Markdown."""

import hashlib
import json

import numpy as np
import pytest

from skyeye_core.classes import bev_id, fv_id
from skyeye_core.data import ArrayFrame, write_extract
from skyeye_core.errors import InputError
from skyeye_core.evaluate import evaluate, ipm_bev
from skyeye_core.geometry import LITE_GRID, R_BASE_CAM_OPTICAL, GridSpec, make_K, make_T
from skyeye_ros.cli import main

GRID = GridSpec(x_min_m=-10.25, y_min_m=-3.0, z_min_m=-0.25, voxel_m=0.5, num_x=41, num_y=10, num_z=41, bev_subdiv=1)
K = make_K(100.0, 100.0, 50.0, 40.0)
W, H = 100, 80
T_BASE_CAM = make_T(R_BASE_CAM_OPTICAL, [0.0, 0.0, 1.5])


def _fv(seed: int) -> np.ndarray:
    fv = np.full((H, W), fv_id("sky"), np.uint8)
    fv[40:] = fv_id("road")
    fv[45:, :30] = fv_id("sidewalk")
    fv[50:60, 60 + seed: 75 + seed] = fv_id("car")
    return fv


def _frames(n: int, with_gt: bool = True) -> list[ArrayFrame]:
    rng = np.random.default_rng(0)
    out = []
    for i in range(n):
        fv = _fv(i)
        gt = ipm_bev(fv, K, T_BASE_CAM, GRID) if with_gt else None
        T = make_T(np.eye(3), [0.0, 0.0, float(i)])
        out.append(ArrayFrame(stamp_ns=i * 100_000_000, T_odom_cam=T, rgb=rng.integers(0, 255, (H, W, 3), np.uint8),
                              fv_labels=fv, bev_gt=gt))
    return out


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return write_extract(tmp_path_factory.mktemp("ev") / "ex", K, T_BASE_CAM, _frames(3), grid=GRID)


class EchoGT:
    """Model double: looks the frame's BEV GT up by its image (so it 'predicts' the GT exactly)."""

    def __init__(self, extract_dir, grid, image_wh=None):
        from skyeye_core.data.extract import Extract

        ex = Extract(extract_dir)
        self.name, self.grid, self.image_wh = "echo", grid, image_wh
        self.table = {hashlib.sha1(ex.rgb(i).tobytes()).hexdigest(): ex.bev_gt(i) for i in range(len(ex))}

    def predict(self, image_rgb, K):
        return self.table[hashlib.sha1(image_rgb.tobytes()).hexdigest()]


def test_model_that_outputs_the_gt_scores_100_and_ipm_of_its_own_projection_too(tiny):
    res = evaluate(EchoGT(tiny, GRID), [tiny], baseline="ipm")
    m, ipm = res["metrics"], res["baselines"]["ipm"]
    assert res["frames"] == 3 and m["frames"] == 3
    assert m["miou_present"] == pytest.approx(100.0, abs=1e-3)
    assert ipm["miou_present"] == pytest.approx(100.0, abs=1e-3)
    assert m["present"]["car"] and not m["present"]["truck"]
    # mIoU over all 8 classes: 3 present (road, sidewalk, car) at 100, 5 absent at 0
    assert m["miou"] == pytest.approx(300 / 8, abs=1e-3)
    assert m["cells"] == ipm["cells"] > 0
    assert "| echo |" in res["table_md"] and "| IPM | no |" in res["table_md"] and "absent" in res["table_md"]


def test_predicting_nothing_scores_zero(tiny):
    class Blind(EchoGT):
        def predict(self, image_rgb, K):
            return np.full(GRID.bev_shape_zx, 255, np.uint8)

    res = evaluate(Blind(tiny, GRID), tiny)
    assert res["metrics"]["miou_present"] == 0.0 and res["metrics"]["cells"] > 0


def test_every_and_max_frames_pick_frames(tiny):
    assert evaluate(EchoGT(tiny, GRID), tiny, every=2)["frames"] == 2
    assert evaluate(EchoGT(tiny, GRID), tiny, max_frames=1)["frames"] == 1


def test_missing_bev_gt_names_the_command(tmp_path):
    ex = write_extract(tmp_path / "nogt", K, T_BASE_CAM, _frames(2, with_gt=False), grid=GRID)
    with pytest.raises(InputError, match=r"skyeye evaluate: .*bev_gt.*no BEV ground truth"):
        evaluate(None, ex, baseline="ipm")


def test_grid_mismatch_is_a_clear_error(tiny):
    with pytest.raises(InputError, match="BEV grid"):
        evaluate(EchoGT(tiny, LITE_GRID), tiny)


def test_image_of_another_size_is_resized_with_its_intrinsics(tiny):
    seen = {}

    class SizeProbe(EchoGT):
        def predict(self, image_rgb, K):
            from skyeye_core.evaluate.predictors import prepare_frame

            img, K2 = prepare_frame(image_rgb, K, (200, 160))
            seen["shape"], seen["K"] = img.shape, K2
            return np.full(GRID.bev_shape_zx, 0, np.uint8)

    evaluate(SizeProbe(tiny, GRID), tiny, max_frames=1)
    assert seen["shape"] == (160, 200, 3)
    assert seen["K"][0, 0] == pytest.approx(200.0) and seen["K"][0, 2] == pytest.approx(100.5)


def test_cli_baseline_only_writes_json_and_markdown(tiny, tmp_path, capsys):
    js, md = tmp_path / "r.json", tmp_path / "r.md"
    assert main(["evaluate", "none", str(tiny), "--baseline", "ipm", "--json", str(js), "--markdown", str(md),
                 "--no-progress"]) == 0
    res = json.loads(js.read_text())
    assert res["baselines"]["ipm"]["miou_present"] == pytest.approx(100.0, abs=1e-3)
    assert md.read_text().startswith("| Method | GT? |")
    out = capsys.readouterr().out
    assert "absent from the GT" in out
    assert "mIoU by forward distance, ipm: 0-10 m " in out and "model" not in res["by_distance"]


def test_cli_missing_model_file_is_one_line_error(tiny, tmp_path, capsys):
    assert main(["evaluate", str(tmp_path / "nope.pt"), str(tiny), "--no-progress"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("skyeye evaluate: error:") and "nope.pt" in err and "\n" not in err


def test_car_cells_in_ipm_gt_exist(tiny):
    from skyeye_core.data.extract import Extract

    assert np.any(Extract(tiny).bev_gt(0) == bev_id("car"))


TINY_PROFILE = {
    "name": "tiny", "image_wh": [128, 96],
    "grid": GRID.to_dict(),
    "encoder": {"backbone": "mobilenet_v3_small", "neck_channels": 16, "fusion_channels": 8, "out_channels": 8},
    "lifting": {"depth_bins": 10, "depth_hidden": 8, "conv3d_channels": [8, 8], "sampler": "separable"},
}


@pytest.fixture(scope="module")
def tiny_ckpt(tmp_path_factory):
    """A tiny (untrained) network on the test GRID saved as RUN/last.pt."""
    import torch

    from skyeye_core.model.checkpoint import save_checkpoint
    from skyeye_core.model.config import profile_from_dict
    from skyeye_core.model.skyeye import SkyEyeNet

    torch.manual_seed(0)
    net = SkyEyeNet(profile_from_dict(TINY_PROFILE))
    return save_checkpoint(tmp_path_factory.mktemp("ck") / "run" / "last.pt", net)


def test_checkpoint_is_loaded_resized_and_scored(tiny, tiny_ckpt):
    res = evaluate(tiny_ckpt, tiny, max_frames=2)
    assert res["model"]["name"] == "run" and res["model"]["image_wh"] == [128, 96]
    assert res["metrics"]["frames"] == 2 and res["metrics"]["cells"] > 0
    assert 0.0 <= res["metrics"]["miou"] <= 100.0
    assert res["metrics"]["coverage"] == pytest.approx(1.0)  # argmax predicts a class on every cell


def _constant_onnx(path, class_id: int):
    """A contract-conforming ONNX graph on GRID whose classes ignore the input (all ``class_id``)."""
    import onnx
    from onnx import TensorProto, helper

    from skyeye_core.export import METADATA_KEY, ModelMetadata

    z, x = GRID.bev_shape_zx
    nodes = [helper.make_node("Constant", [], ["bev_classes"],
                              value=helper.make_tensor("c", TensorProto.UINT8, [1, z, x], [class_id] * (z * x))),
             helper.make_node("Constant", [], ["bev_confidence"],
                              value=helper.make_tensor("f", TensorProto.FLOAT, [1, z, x], [1.0] * (z * x)))]
    graph = helper.make_graph(
        nodes, "const",
        [helper.make_tensor_value_info("image", TensorProto.UINT8, [1, "H", "W", 3]),
         helper.make_tensor_value_info("intrinsics", TensorProto.FLOAT, [1, 3, 3])],
        [helper.make_tensor_value_info("bev_classes", TensorProto.UINT8, [1, z, x]),
         helper.make_tensor_value_info("bev_confidence", TensorProto.FLOAT, [1, z, x])])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 9
    helper.set_model_props(model, {METADATA_KEY: ModelMetadata(grid=GRID, image_wh=(W, H), profile="const").to_json()})
    onnx.save(model, str(path))
    return path


def test_onnx_model_that_says_road_everywhere_scores_road_share(tiny, tmp_path, capsys):
    from skyeye_core.data.extract import Extract

    onnx_path = _constant_onnx(tmp_path / "road.onnx", bev_id("road"))
    ex = Extract(tiny)
    gts = np.stack([ex.bev_gt(i) for i in range(len(ex))])
    known = gts != 255
    road_share = 100.0 * np.count_nonzero(gts == bev_id("road")) / np.count_nonzero(known)
    js = tmp_path / "r.json"
    assert main(["evaluate", str(onnx_path), str(tiny), "--json", str(js), "--no-progress"]) == 0
    res = json.loads(js.read_text())
    assert res["model"]["name"] == "road" and res["model"]["profile"] == "const"
    assert res["metrics"]["per_class"]["road"] == pytest.approx(road_share, abs=1e-3)  # TP = road, FP = the rest
    assert res["metrics"]["per_class"]["car"] == 0.0 and res["metrics"]["present"]["car"]
    assert "| road |" in capsys.readouterr().out


def _pitched_world_fv(K_, T_base_cam, w, h):
    """FV labels of a flat world (road, sidewalk left of x = -2.25 m, terrain beyond z = 12.25 m, sky) seen by a camera
    mounted with ``T_base_cam`` 1.5 m above the ground, rendered by intersecting each pixel's ray with the ground."""
    from skyeye_core.geometry import R_cam_grid_of_mount

    R = R_cam_grid_of_mount(T_base_cam)
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    rays_cam = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(K_).T
    rays = rays_cam @ R  # grid frame (R.T @ ray for each pixel)
    fv = np.full((h, w), fv_id("sky"), np.uint8)
    ground = rays[..., 1] > 1e-6
    t = np.where(ground, 1.5 / np.where(ground, rays[..., 1], 1.0), 0.0)
    x, z = rays[..., 0] * t, rays[..., 2] * t
    fv[ground] = fv_id("road")
    fv[ground & (x < -2.25)] = fv_id("sidewalk")  # boundaries on cell edges, not centres
    fv[ground & (z > 12.25)] = fv_id("terrain")
    return fv


def test_pitched_camera_images_are_levelled_so_a_level_camera_model_matches_the_gt(tmp_path):
    """Known answer: a 'model' that projects the image it sees as a level camera would (IPM with a level mounting)
    reproduces the GT of a camera pitched 4 degrees down only when evaluate levels the images first."""
    from skyeye_core.sim.drive import make_T_base_cam

    K4 = make_K(400.0, 400.0, 201.5, 161.5)  # the module K for a 4x larger image (fine IPM sampling)

    T_pitched, T_level = make_T_base_cam(4.0, height_m=1.5), make_T_base_cam(0.0, height_m=1.5)
    fv = _pitched_world_fv(K4, T_pitched, 4 * W, 4 * H)
    gt = ipm_bev(fv, K4, T_pitched, GRID)
    frames = [ArrayFrame(stamp_ns=i * 100_000_000, T_odom_cam=make_T(np.eye(3), [0.0, 0.0, float(i)]),
                         rgb=np.repeat(fv[:, :, None], 3, axis=2), fv_labels=fv, bev_gt=gt) for i in range(2)]
    ex = write_extract(tmp_path / "pitched", K4, T_pitched, frames, grid=GRID)

    class LevelCameraIPM:
        name, grid, image_wh = "level-ipm", GRID, None

        def predict(self, image_rgb, K_):
            return ipm_bev(image_rgb[:, :, 0], K_, T_level, GRID)

    class IdealLevelCamera(LevelCameraIPM):  # the same world rendered by a level camera: the best levelling can do
        def predict(self, image_rgb, K_):
            return ipm_bev(_pitched_world_fv(K_, T_level, 4 * W, 4 * H), K_, T_level, GRID)

    levelled = evaluate(LevelCameraIPM(), ex)
    raw = evaluate(LevelCameraIPM(), ex, level=False)
    ideal = evaluate(IdealLevelCamera(), ex)
    assert levelled["extracts"][0]["levelled_pitch_roll_deg"] == pytest.approx([4.0, 0.0], abs=1e-6)
    assert raw["extracts"][0]["levelled_pitch_roll_deg"] is None
    # the two cameras' IPMs sample the ground at different pixels, so even the ideal differs from the GT far away;
    # the levelled images come within 1 pp of it (bilinear resampling of label ids only disturbs boundaries)
    for c in ("road", "sidewalk", "terrain"):
        assert levelled["metrics"]["per_class"][c] == pytest.approx(ideal["metrics"]["per_class"][c], abs=1.0), c
        assert levelled["metrics"]["per_class"][c] > 90.0, c
    assert ideal["metrics"]["miou_present"] > 80.0
    assert levelled["metrics"]["miou_present"] > raw["metrics"]["miou_present"] + 15.0


def test_distance_bands_split_the_cells_by_the_forward_distance_of_their_centres():
    from skyeye_core.evaluate.split_eval import band_masks

    # GRID: z_min -0.25 m, 0.5 m cells: row j's centre at 0.5 j m; rows 0-19 < 10 m, 20-39 in [10, 20), 40 in [20, 35)
    b = band_masks(GRID)
    assert list(b) == ["0-10", "10-20", "20-35", "35+"]
    assert [int(m[:, 0].sum()) for m in b.values()] == [20, 20, 1, 0]
    assert b["0-10"][19].all() and not b["0-10"][20].any() and b["10-20"][20].all()
    assert sum(m.astype(int) for m in b.values()).min() == 1  # every cell in exactly one band


def test_a_model_right_only_near_scores_100_near_and_misses_beyond(tiny):
    class NearOnly(EchoGT):
        def predict(self, image_rgb, K):
            p = super().predict(image_rgb, K).copy()
            p[20:] = 255  # no prediction from 10 m on
            return p

    res = evaluate(NearOnly(tiny, GRID), [tiny], baseline="ipm")
    near, mid = res["by_distance"]["model"]["0-10"], res["by_distance"]["model"]["10-20"]
    assert near["cells"] > 0 and mid["cells"] > 0
    assert near["per_class"]["road"] == pytest.approx(100.0) and mid["per_class"]["road"] == 0.0
    assert near["cells"] + mid["cells"] + res["by_distance"]["model"]["20-35"]["cells"] == res["metrics"]["cells"]
    assert res["by_distance"]["ipm"]["10-20"]["per_class"]["road"] == pytest.approx(100.0)
