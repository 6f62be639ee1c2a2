"""int8 export (issue 19): the ONNX contract of fp32 kept, the geometry fp32, agreement with fp32, compare, errors.

A random-init tiny network (small grid and image) is exported once (cached in pytest's cache directory under a key
of the export sources) and quantized through the CLI on a 6-frame fixture extract.
"""

import hashlib
import json

import numpy as np
import onnx
import pytest
import yaml

from skyeye_core.data import ArrayFrame, write_extract
from skyeye_core.data.extract import Extract
from skyeye_core.errors import InputError
from skyeye_core.evaluate.predictors import prepare_frame
from skyeye_core.export import ModelMetadata, OnnxBevModel
from skyeye_core.export.graph_paths import analyse_paths, geometry_violations, quantized_nodes
from skyeye_core.export.quantize import calibration_indices, quantize_onnx, report_path_for
from skyeye_core.geometry import R_BASE_CAM_OPTICAL, GridSpec, make_K, make_T
from skyeye_ros.cli import main

TINY = {
    "name": "tiny", "image_wh": [128, 96],
    "grid": {"x_min_m": -12.0, "y_min_m": -6.0, "z_min_m": 0.0, "voxel_m": 2.0,
             "num_x": 12, "num_y": 4, "num_z": 10, "bev_subdiv": 2},
    "encoder": {"backbone": "mobilenet_v3_small", "neck_channels": 16, "fusion_channels": 8, "out_channels": 8},
    "lifting": {"depth_bins": 10, "depth_hidden": 8, "conv3d_channels": [8, 8], "sampler": "separable"},
}
AGREEMENT_BAR = 0.85  # mean fraction of BEV cells with the fp32 class (measured 0.95-0.97 on this fixture)


def _frames(grid: GridSpec, n: int = 6) -> list[ArrayFrame]:
    """Sky over road with a moving red box, noise on top (160x120, another size than the model's 128x96)."""
    rng = np.random.default_rng(0)
    z, x = grid.bev_shape_zx
    out = []
    for i in range(n):
        img = np.zeros((120, 160, 3), np.uint8)
        img[:60] = (135, 180, 235)
        img[60:] = (90, 90, 95)
        img[50 - i:75, 20 + 5 * i:60 + 5 * i] = (180, 30, 30)
        img = np.clip(img.astype(int) + rng.integers(-20, 20, img.shape), 0, 255).astype(np.uint8)
        gt = np.full((z, x), 255, np.uint8)
        gt[: z // 2] = 0
        gt[: z // 2, : x // 4] = 1
        out.append(ArrayFrame(stamp_ns=i * 100_000_000, T_odom_cam=make_T(np.eye(3), [0.0, 0.0, float(i)]), rgb=img,
                              fv_labels=None, bev_gt=gt))
    return out


EXPORT_SOURCES = ("skyeye_core/model", "skyeye_core/export/onnx_export.py", "skyeye_core/export/metadata.py",
                  "skyeye_core/profiles", "skyeye_core/geometry")


def _tiny_fp32(repo_root, cache_dir):
    """The tiny random-init fp32 export, cached under a key of its sources (the export takes 20-90 s here)."""
    h = hashlib.sha256(json.dumps(TINY, sort_keys=True).encode())
    for rel in EXPORT_SOURCES:
        root = repo_root / rel
        for f in sorted([root] if root.is_file() else root.rglob("*")):
            if f.suffix in (".py", ".yaml") and f.is_file():
                h.update(str(f.relative_to(repo_root)).encode() + f.read_bytes())
    path = cache_dir / f"tiny-random-{h.hexdigest()[:16]}.onnx"
    if not path.exists():
        import torch

        from skyeye_core.export.onnx_export import export

        for old in cache_dir.glob("tiny-random-*.onnx"):
            old.unlink()
        torch.set_num_threads(1)
        profile = cache_dir / "tiny.yaml"
        profile.write_text(yaml.safe_dump(TINY))
        export(None, path, profile=str(profile), random_init=True)
    return path


@pytest.fixture(scope="module")
def int8(tmp_path_factory, pytestconfig, repo_root):
    """(fp32 path, int8 path, extract dir, report) of the tiny model; the int8 one made through the CLI."""
    tmp = tmp_path_factory.mktemp("int8")
    grid = GridSpec(**TINY["grid"])
    ex = write_extract(tmp / "ex", make_K(120.0, 120.0, 80.0, 60.0), make_T(R_BASE_CAM_OPTICAL, [0.0, 0.0, 1.5]),
                       _frames(grid), grid=grid)
    fp32 = _tiny_fp32(repo_root, pytestconfig.cache.mkdir("skyeye_int8_tiny"))
    out = tmp / "tiny_int8.onnx"
    assert main(["export", "--int8", "--from-onnx", str(fp32), "--calibrate", str(ex), "--calib-frames", "4",
                 "--out", str(out)]) == 0
    report = json.loads(report_path_for(out).read_text())
    return fp32, out, ex, report


def _sig(path):
    proto = onnx.load(str(path))

    def one(v):
        t = v.type.tensor_type
        return t.elem_type, [d.dim_param or d.dim_value for d in t.shape.dim]

    return {i.name: one(i) for i in proto.graph.input}, {o.name: one(o) for o in proto.graph.output}


def test_int8_keeps_the_contract_and_records_the_quantization(int8):
    fp32, path, ex, report = int8
    assert _sig(path) == _sig(fp32)  # same names, dtypes, (dynamic) shapes
    ins, outs = _sig(path)
    assert ins["image"][0] == onnx.TensorProto.UINT8 and ins["intrinsics"][0] == onnx.TensorProto.FLOAT
    assert outs["bev_classes"][0] == onnx.TensorProto.UINT8 and outs["bev_confidence"][0] == onnx.TensorProto.FLOAT
    m32, m8 = OnnxBevModel(fp32, num_threads=1), OnnxBevModel(path, num_threads=1)  # the node's loader takes it
    assert m32.metadata.quantization is None
    q = m8.metadata.quantization
    assert q["scheme"] == "ort-static-qdq-u8s8-per-channel" and q["frames"] == 4
    assert q["calibration_extract"] == str(ex) and q["frame_indices"] == [0, 2, 3, 5]
    assert m8.metadata.grid == m32.metadata.grid and m8.metadata.image_wh == m32.metadata.image_wh
    # the report lists real int8 nodes: every quantized conv is fed by DequantizeLinear on data and weights
    assert report["quantized_op_types"]["Conv"] == len(quantized_nodes(onnx.load(str(path)))) > 50
    assert report["fp32_conv3d_nodes"] and report["fp32_head_nodes"] and report["fp32_geometry_nodes"]
    names = {n["name"] for n in report["quantized_nodes"]}
    assert not names & set(report["fp32_geometry_nodes"] + report["fp32_conv3d_nodes"] + report["fp32_head_nodes"])


def test_no_quantize_linear_on_the_intrinsics_path(int8):
    fp32, path, _, report = int8
    q = onnx.load(str(path))
    assert geometry_violations(q) == []
    geometry = analyse_paths(q).geometry
    assert "intrinsics" in geometry
    qdq_inputs = {x for n in q.graph.node if n.op_type in ("QuantizeLinear", "DequantizeLinear") for x in n.input}
    assert not qdq_inputs & geometry
    # the geometry nodes of the fp32 graph are all still there, unquantized
    names = {n.name for n in q.graph.node}
    assert set(report["fp32_geometry_nodes"]) <= names


def test_kept_3d_convs_are_not_wrapped_in_qdq_when_their_neighbours_are_quantizable(int8, tmp_path):
    """With LeakyRelu / Mul quantizable, the voxel tensors around the fp32 3-D convs still stay fp32 (else ORT would
    quantize the convs' weights on load and run them as int8)."""
    from skyeye_core.export.graph_paths import between_qdq

    fp32, _, ex, _ = int8
    rep = quantize_onnx(fp32, tmp_path / "ops.onnx", ex, calib_frames=2,
                        op_types=("Conv", "MatMul", "Gemm", "Add", "Mul", "LeakyRelu", "Concat", "Resize"))
    q = onnx.load(str(tmp_path / "ops.onnx"))
    assert rep["fp32_conv3d_nodes"] and rep["fp32_neighbour_nodes"]
    assert between_qdq(q, rep["fp32_conv3d_nodes"] + rep["fp32_head_nodes"]) == []
    producer = {o: n for n in q.graph.node for o in n.output}
    for n in q.graph.node:
        if n.name in rep["fp32_conv3d_nodes"]:
            assert producer[n.input[0]].op_type != "DequantizeLinear"
    assert "LeakyRelu" in rep["quantized_op_types"] and geometry_violations(q) == []


def test_geometry_violation_is_detected_on_a_quantized_intrinsics(int8):
    fp32, *_ = int8
    m = onnx.load(str(fp32))
    consumer = next(n for n in m.graph.node if "intrinsics" in n.input)
    m.graph.initializer.extend([onnx.numpy_helper.from_array(np.array(0.01, np.float32), "k_scale"),
                                onnx.numpy_helper.from_array(np.array(0, np.uint8), "k_zero")])
    q = onnx.helper.make_node("QuantizeLinear", ["intrinsics", "k_scale", "k_zero"], ["k_q"], name="bad_q")
    dq = onnx.helper.make_node("DequantizeLinear", ["k_q", "k_scale", "k_zero"], ["k_dq"], name="bad_dq")
    consumer.input[list(consumer.input).index("intrinsics")] = "k_dq"
    m.graph.node.insert(0, dq)
    m.graph.node.insert(0, q)
    bad = geometry_violations(m)
    assert bad and "bad_q" in bad[0]


def test_paths_known_answer_on_a_small_graph():
    """image -> Conv -> MatMul(with a K-derived matrix) -> Conv; K -> Mul -> Unsqueeze; Shape(image) is static."""
    h = onnx.helper
    f = onnx.TensorProto.FLOAT
    w = onnx.numpy_helper.from_array(np.ones((2, 3, 1, 1), np.float32), "w")
    nodes = [
        h.make_node("Cast", ["image"], ["x"], to=f, name="cast"),
        h.make_node("Conv", ["x", "w"], ["feat"], name="conv_a"),
        h.make_node("Shape", ["image"], ["shp"], name="shape"),
        h.make_node("Mul", ["intrinsics", "two"], ["k2"], name="k_mul"),
        h.make_node("MatMul", ["feat", "k2"], ["lifted"], name="lift"),
        h.make_node("Conv", ["lifted", "w2"], ["out"], name="conv_b"),
    ]
    g = h.make_graph(nodes, "g", [h.make_tensor_value_info("image", onnx.TensorProto.UINT8, [1, 3, 3, 3]),
                                  h.make_tensor_value_info("intrinsics", f, [3, 3])],
                     [h.make_tensor_value_info("out", f, None)],
                     [w, onnx.numpy_helper.from_array(np.float32(2.0), "two"),
                      onnx.numpy_helper.from_array(np.ones((2, 2, 1, 1), np.float32), "w2")])
    p = analyse_paths(h.make_model(g))
    assert p.geometry_nodes == ("k_mul", "lift")  # computes from K / reads a K-derived tensor
    assert p.static_nodes == ("shape",)
    assert p.data_nodes == ("cast", "conv_a", "conv_b")
    assert {"intrinsics", "k2"} <= p.geometry and "lifted" not in p.geometry and "shp" not in p.image_data


def test_int8_classes_agree_with_fp32_on_most_cells(int8):
    fp32, path, ex_dir, _ = int8
    a, b = OnnxBevModel(fp32, num_threads=1), OnnxBevModel(path, num_threads=1)
    ex = Extract(ex_dir)
    agree = []
    for i in (1, 4):  # frames not used for calibration (0, 2, 3, 5)
        img, K = prepare_frame(ex.rgb(i), ex.K_of(i), a.metadata.image_wh)
        ra, rb = a.run(img, K), b.run(img, K)
        assert rb.classes.shape == ra.classes.shape and rb.classes.dtype == np.uint8
        agree.append(float(np.mean(ra.classes == rb.classes)))
    assert np.mean(agree) >= AGREEMENT_BAR, agree


def test_evaluate_compare_prints_the_difference(int8, capsys, tmp_path):
    fp32, path, ex, _ = int8
    out = tmp_path / "cmp.json"
    assert main(["evaluate", str(fp32), str(ex), "--compare", str(path), "--threads", "1", "--no-progress",
                 "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "difference (pp)" in text and "| **mIoU** |" in text and "| tiny_int8 |" in text
    res = json.loads(out.read_text())
    c = res["compare"]
    assert res["frames"] == c["metrics"]["frames"] == 6 and res["metrics"]["cells"] == c["metrics"]["cells"]
    assert c["miou_diff_pp"] == pytest.approx(c["metrics"]["miou"] - res["metrics"]["miou"], abs=1e-3)
    assert c["class_agreement"] >= AGREEMENT_BAR


def test_compare_with_itself_is_zero_difference(int8):
    from skyeye_core.export.compare import compare_models

    fp32, _, ex, _ = int8
    res = compare_models(fp32, fp32, ex, num_threads=1, max_frames=2)
    assert res["compare"]["class_agreement"] == 1.0 and set(res["compare"]["diff_pp"].values()) == {0.0}


def test_bad_input_gives_one_line_errors(int8, tmp_path, capsys):
    fp32, path, ex, _ = int8
    missing = tmp_path / "nope"
    with pytest.raises(InputError, match="manifest.json: not found"):
        quantize_onnx(fp32, tmp_path / "a.onnx", missing)
    empty = tmp_path / "empty"
    import shutil

    shutil.copytree(ex, empty)
    (empty / "frames.jsonl").write_text("")
    with pytest.raises(InputError, match="no frames to calibrate on"):
        quantize_onnx(fp32, tmp_path / "a.onnx", empty)
    with pytest.raises(InputError, match="already quantized"):
        quantize_onnx(path, tmp_path / "a.onnx", ex)
    with pytest.raises(InputError, match="file not found"):
        quantize_onnx(tmp_path / "none.onnx", tmp_path / "a.onnx", ex)
    assert not (tmp_path / "a.onnx").exists()
    capsys.readouterr()
    for argv in (["--int8", "--from-onnx", str(fp32), "--calibrate", str(empty)],
                 ["--int8", "--from-onnx", str(fp32)],
                 ["--calibrate", str(ex), "--from-onnx", str(fp32)],
                 ["--int8", "--from-onnx", str(fp32), "--calibrate", str(ex), "--calib-frames", "0"]):
        assert main(["export", *argv, "--out", str(tmp_path / "b.onnx")]) != 0
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and err, argv
    assert not (tmp_path / "b.onnx").exists()


def test_export_checkpoint_int8_exports_then_quantizes(int8, tmp_path, monkeypatch, capsys):
    """``skyeye export CKPT --int8``: the fp32 export (faked here by the cached file) is quantized; a bad extract fails
    before the export runs."""
    import shutil

    import skyeye_core.export.onnx_export as onnx_export

    fp32, _, ex, _ = int8
    calls = []

    def fake_export(checkpoint, out, **kw):
        calls.append(checkpoint)
        shutil.copy(fp32, out)
        return out

    monkeypatch.setattr(onnx_export, "export", fake_export)
    out = tmp_path / "c_int8.onnx"
    assert main(["export", str(tmp_path / "run.pt"), "--int8", "--calibrate", str(ex), "--calib-frames", "2",
                 "--int8-ops", "Conv", "--out", str(out)]) == 0
    assert "int8: quantized Conv" in capsys.readouterr().out
    q = OnnxBevModel(out, num_threads=1).metadata.quantization
    assert q["source_model"] == "checkpoint run.pt" and q["op_types"] == ["Conv"] and q["frames"] == 2
    assert main(["export", str(tmp_path / "run.pt"), "--int8", "--calibrate", str(tmp_path / "nope"),
                 "--out", str(tmp_path / "d.onnx")]) != 0
    assert len(calls) == 1 and "manifest.json: not found" in capsys.readouterr().err


def test_metadata_quantization_field_round_trip():
    grid = GridSpec(**TINY["grid"])
    m = ModelMetadata(grid=grid)
    assert "quantization" not in json.loads(m.to_json())  # fp32 files unchanged
    q = {"scheme": "s", "calibration_extract": "/x", "frames": 3}
    back = ModelMetadata.from_json(ModelMetadata(grid=grid, quantization=q).to_json())
    assert back.quantization == q and back.grid == grid
    bad = json.loads(m.to_json())
    bad["quantization"] = {"scheme": "s"}
    with pytest.raises(ValueError, match="quantization"):
        ModelMetadata.from_json(json.dumps(bad))


def test_calibration_indices_spread_evenly():
    assert calibration_indices(10, 4) == [0, 3, 6, 9]
    assert calibration_indices(3, 8) == [0, 1, 2]
