"""Plain-Python parts of the node: slot/worker, CameraInfo sync, reject log, parameters,
preprocessing, statistics, the parameter file and the launch file (no DDS traffic)."""

from __future__ import annotations

import dataclasses
import math
import py_compile
import threading
import time

import numpy as np
import pytest
import yaml

from skyeye_core.errors import InputError
from skyeye_core.geometry import R_BASE_CAM_OPTICAL, make_K, project
from skyeye_ros.node.diagnostics import NodeStats
from skyeye_ros.node.order import STALE_RESTART_FRAMES, SequenceGaps, StampOrder
from skyeye_ros.node.params import PARAM_SPECS, params_from_values, validate_parameter
from skyeye_ros.node.preprocess import aspect_mismatch, prepare_input
from skyeye_ros.node.rejects import FrameRejected, RejectLog
from skyeye_ros.node.slot import LatestSlot, Worker
from skyeye_ros.node.sync import CameraIntrinsics, InfoCache


def defaults(**over):
    values = {s.name: s.default for s in PARAM_SPECS}
    values["model"] = "model.onnx"
    values.update(over)
    return values


# ---- slot and worker -----------------------------------------------------------------
def test_slot_keeps_only_the_newest_and_reports_replacements():
    slot = LatestSlot()
    assert slot.put(1) is False
    assert slot.put(2) is True  # 1 was never taken: dropped as stale
    assert slot.put(3) is True
    assert slot.take(0.0) == 3
    assert slot.take(0.01) is None
    slot.put(4)
    slot.close()
    assert slot.take(0.0) is None  # closed: waiters wake up empty-handed


def test_worker_survives_a_failing_frame_and_handles_the_next():
    slot, seen, errors = LatestSlot(), [], []
    done = threading.Event()

    def handle(item):
        if item == "bad":
            raise RuntimeError("boom")
        seen.append(item)
        done.set()

    worker = Worker(slot, handle, errors.append)
    worker.start()
    slot.put("bad")
    assert _wait(lambda: errors)
    slot.put("good")
    assert done.wait(5.0)
    assert worker.stop(5.0)
    assert seen == ["good"] and isinstance(errors[0], RuntimeError)


def _wait(pred, timeout_s=5.0):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.01)
    return False


# ---- CameraInfo sync -------------------------------------------------------------------
def _info(stamp_ns, wh=(64, 32), error=None):
    K = None if error else make_K(50.0, 50.0, 32.0, 16.0)
    return CameraIntrinsics(K, None if error else wh, stamp_ns, "cam", error=error)


def test_exact_sync_matches_the_stamp_and_names_what_is_missing():
    cache = InfoCache(maxlen=3, topic="/cam/camera_info")
    for s in (10, 20, 30):
        cache.add(_info(s))
    assert cache.lookup(20, (64, 32), "exact").stamp_ns == 20
    with pytest.raises(FrameRejected) as exc:
        cache.lookup(25, (64, 32), "exact")
    assert exc.value.reason == "no_camera_info" and "/cam/camera_info" in str(exc.value)
    cache.add(_info(40))  # evicts 10 (maxlen 3)
    with pytest.raises(FrameRejected):
        cache.lookup(10, (64, 32), "exact")


def test_latest_sync_falls_back_to_the_newest_of_the_same_size():
    cache = InfoCache()
    with pytest.raises(FrameRejected) as exc:
        cache.lookup(5, (64, 32), "latest")
    assert exc.value.reason == "no_camera_info"
    cache.add(_info(10))
    cache.add(_info(20))
    assert cache.lookup(99, (64, 32), "latest").stamp_ns == 20
    with pytest.raises(FrameRejected) as exc:
        cache.lookup(99, (640, 480), "latest")
    assert exc.value.reason == "size_mismatch" and "640x480" in str(exc.value) and "64x32" in str(exc.value)


def test_unusable_info_rejects_its_image_with_the_reason():
    cache = InfoCache()
    cache.add(_info(10, error="K[0] is 0: uncalibrated camera"))
    with pytest.raises(FrameRejected) as exc:
        cache.lookup(10, (64, 32), "exact")
    assert exc.value.reason == "camera_info" and "uncalibrated" in str(exc.value)


def test_exact_sync_waits_for_an_info_that_arrives_after_the_image():
    cache = InfoCache()
    threading.Timer(0.05, lambda: cache.add(_info(7))).start()
    assert cache.lookup(7, (64, 32), "exact", wait_s=5.0).stamp_ns == 7


# ---- reject log --------------------------------------------------------------------------
def test_reject_log_throttles_per_reason_and_counts_suppressed_lines():
    now = [0.0]
    lines = []
    log = RejectLog(lines.append, period_s=5.0, clock=lambda: now[0])
    assert log.report("image", "bad encoding")
    assert not log.report("image", "bad encoding")
    assert log.report("no_camera_info", "none yet")  # another reason is not held back
    now[0] = 6.0
    assert log.report("image", "bad encoding")
    assert len(lines) == 3 and "[image]" in lines[0] and "1 more" in lines[2]


def test_frame_rejected_is_an_input_error_with_a_known_reason():
    assert isinstance(FrameRejected("image", "x"), InputError)
    with pytest.raises(ValueError):
        FrameRejected("nonsense", "x")


# ---- parameters ------------------------------------------------------------------------------
def test_defaults_validate_and_build_frozen_params():
    p = params_from_values(defaults())
    assert p.image_transport == "raw" and p.info_sync == "exact" and p.grid_frame == ""
    assert p.class_costs == (0, 50, 100, 60, 100, 100, 100, 100)
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.model = "other.onnx"  # frozen


@pytest.mark.parametrize(
    "name, value, words",
    [
        ("image_transport", "theora", "not one of"),
        ("info_sync", "nearest", "not one of"),
        ("confidence_threshold", 1.5, "<= 1.0"),
        ("camera_height", -1.0, ">= 0.0"),
        ("class_costs", [0, 50, 101, 60, 100, 100, 100, 100], "[0, 100]"),
        ("camera_to_grid_frame_xyz", [0.0, 1.0], "expected 3 values"),
        ("num_threads", -2, ">= 0"),
    ],
)
def test_bad_parameter_values_are_named(name, value, words):
    reason = validate_parameter(name, value)
    assert reason and name in reason and words in reason
    with pytest.raises(InputError, match=name):
        params_from_values(defaults(**{name: value}))


def test_empty_model_means_the_shipped_int8_file_and_its_absence_is_named(tmp_path, monkeypatch):
    from skyeye_ros import shipped

    shipped_file = tmp_path / "pkg" / "models" / shipped.DEFAULT_MODEL
    shipped_file.parent.mkdir(parents=True)
    shipped_file.write_bytes(b"onnx")
    monkeypatch.setattr(shipped, "REPO_MODELS", tmp_path / "checkout_without_models")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "elsewhere"))
    monkeypatch.setattr(shipped.sys, "prefix", str(tmp_path / "venv"))
    with pytest.raises(InputError, match=r"'model' is empty and no shipped skyeye_lite_int8.onnx .*checkout_without"):
        params_from_values(defaults(model=""))
    # installed: share/skyeye_ros/models under an AMENT_PREFIX_PATH entry
    install = tmp_path / "install"
    (install / "share" / "skyeye_ros" / "models").mkdir(parents=True)
    (install / "share" / "skyeye_ros" / "models" / shipped.DEFAULT_MODEL).write_bytes(b"onnx")
    monkeypatch.setenv("AMENT_PREFIX_PATH", f"{tmp_path / 'elsewhere'}:{install}")
    assert params_from_values(defaults(model="")).model == str(install / "share/skyeye_ros/models" / shipped.DEFAULT_MODEL)
    # the checkout comes first; an explicit path is kept as given
    monkeypatch.setattr(shipped, "REPO_MODELS", shipped_file.parent)
    assert params_from_values(defaults(model="")).model == str(shipped_file)
    assert params_from_values(defaults(model="mine.onnx")).model == "mine.onnx"


def test_parameter_intrinsics_need_focal_lengths():
    with pytest.raises(InputError, match="fx"):
        params_from_values(defaults(intrinsics_source="parameters"))
    p = params_from_values(defaults(intrinsics_source="parameters", fx=500.0, fy=500.0, cx=320.0, cy=240.0))
    assert p.fx == 500.0


def test_parameter_file_lists_every_parameter_with_its_default(repo_root):
    data = yaml.safe_load((repo_root / "msg_configs" / "skyeye_bev.yaml").read_text())
    params = data["skyeye_bev"]["ros__parameters"]
    assert set(params) == {s.name for s in PARAM_SPECS}
    for spec in PARAM_SPECS:
        value = params[spec.name]
        if isinstance(spec.default, float):
            assert isinstance(value, float) and value == pytest.approx(spec.default), spec.name
        elif isinstance(spec.default, list):
            assert value == pytest.approx(spec.default), spec.name
            assert type(value[0]) is type(spec.default[0]), spec.name  # ROS typing: 0 vs 0.0 matters
        else:
            assert value == spec.default and type(value) is type(spec.default), spec.name


def test_default_extrinsics_are_a_level_camera_looking_along_body_x():
    from skyeye_core.geometry import rpy_to_R

    rpy = next(s.default for s in PARAM_SPECS if s.name == "camera_to_grid_frame_rpy")
    np.testing.assert_allclose(rpy_to_R(*rpy), R_BASE_CAM_OPTICAL, atol=1e-12)


def test_every_parameter_has_a_description():
    for spec in PARAM_SPECS:
        assert len(spec.description) > 20, spec.name


# ---- preprocessing -----------------------------------------------------------------------------
def test_resize_rescales_intrinsics_so_a_point_keeps_its_place():
    K = make_K(800.0, 800.0, 639.5, 359.5)
    rgb = np.zeros((720, 1280, 3), np.uint8)
    p_cam = np.array([[2.0, 1.0, 10.0]])
    uv_big, _ = project(K, p_cam)
    u, v = int(round(uv_big[0, 0])), int(round(uv_big[0, 1]))
    rgb[v - 8:v + 8, u - 8:u + 8] = 255  # a bright square where the point projects
    small, K_small = prepare_input(rgb, K, (640, 360))
    assert small.shape == (360, 640, 3) and small.flags["C_CONTIGUOUS"]
    uv_small, _ = project(K_small, p_cam)
    assert uv_small[0] == pytest.approx((uv_big[0] + 0.5) * 0.5 - 0.5)
    us, vs = int(round(uv_small[0, 0])), int(round(uv_small[0, 1]))
    assert small[vs, us].min() == 255  # the square is still where the rescaled K projects it


def test_no_resize_when_the_size_already_matches():
    rgb = np.zeros((32, 64, 3), np.uint8)
    K = make_K(50.0, 50.0, 32.0, 16.0)
    out, K2 = prepare_input(rgb, K, (64, 32))
    assert out.shape == rgb.shape and np.array_equal(K2, K)
    assert not aspect_mismatch((1280, 720), (640, 360)) and aspect_mismatch((1280, 720), (704, 192))


# ---- statistics -------------------------------------------------------------------------------
def test_stats_rates_percentiles_and_level():
    now = [0.0]
    stats = NodeStats(window_s=5.0, clock=lambda: now[0])
    snap = stats.snapshot()
    assert snap.level == 1 and "no input" in snap.message
    for i in range(11):  # 10 Hz for 1 s
        now[0] = i * 0.1
        stats.frame_received()
        stats.frame_published(latency_ms=float(10 * (i + 1)), inference_ms=5.0, overhead_ms=1.0)
    snap = stats.snapshot()
    assert snap["input_rate_hz"] == pytest.approx(10.0) and snap["output_rate_hz"] == pytest.approx(10.0)
    stats.frame_received()
    stats.frame_dropped("busy")
    snap = stats.snapshot()
    assert snap["latency_p50_ms"] == pytest.approx(60.0) and snap["frames_dropped_busy"] == 1
    assert snap["frames_dropped_stale"] == 0 and snap["frames_dropped"] == 1 and snap["frames_in_flight"] == 0
    assert snap.level == 0  # busy drops are normal when the camera is faster than the model
    stats.frame_received()
    stats.frame_rejected("image", "/cam/image: unsupported encoding 'bayer_rggb8'")
    snap = stats.snapshot()
    assert snap.level == 1 and snap["rejected_image"] == 1 and "bayer_rggb8" in snap.message
    assert snap["frames_received"] == 13 and snap["frames_dropped"] == 2 and snap["frames_in_flight"] == 0
    assert stats.snapshot().level == 0  # only new rejections warn
    now[0] = 100.0
    assert stats.snapshot()["input_rate_hz"] == 0.0 and not math.isnan(stats.snapshot()["latency_p50_ms"])


def test_every_received_frame_ends_in_exactly_one_counter():
    stats = NodeStats()
    for _ in range(7):
        stats.frame_received()
    assert stats.snapshot()["frames_in_flight"] == 7 and not stats.accounted()
    stats.frame_published(10.0, 5.0, 1.0)
    stats.frame_dropped("busy")
    stats.frame_dropped("stale")
    stats.frame_dropped("shutdown")
    stats.frame_rejected("no_camera_info", "no info")
    stats.frame_rejected("size_mismatch", "96x32 vs 64x32")
    snap = stats.snapshot()
    assert snap["frames_in_flight"] == 1 and snap["frames_dropped"] == 5 and snap["frames_rejected"] == 2
    assert snap.level == 1 and "rejected" in snap.message
    stats.frame_published(12.0, 5.0, 1.0)
    snap = stats.snapshot()
    assert stats.accounted() and snap["frames_received"] == snap["frames_published"] + snap["frames_dropped"]
    assert snap["latency_frames"] == 2 and snap["inference_p50_ms"] == pytest.approx(5.0)
    stats.snapshot()
    stats.messages_lost(3)
    snap = stats.snapshot()
    assert snap["frames_lost_before_node"] == 3 and snap.level == 1 and "lost before reaching the node" in snap.message
    with pytest.raises(ValueError, match="unknown drop reason"):
        stats.frame_dropped("tired")


# ---- input order ---------------------------------------------------------------------------------
def test_an_older_stamp_is_stale_a_resend_is_not_and_a_clock_reset_starts_over():
    order = StampOrder()
    assert order.check(10_000) == "ok" and order.check(10_000) == "ok"  # a resend of the same stamp is served
    assert order.check(9_950) == "stale" and order.newest_ns == 10_000
    assert order.check(10_100) == "ok" and order.run == 0
    # The camera's clock went back for good (driver restart, looped bag): after a few frames the order follows.
    verdicts = [order.check(100 + k) for k in range(STALE_RESTART_FRAMES)]
    assert verdicts == ["stale"] * (STALE_RESTART_FRAMES - 1) + ["restart"]
    assert order.newest_ns == 100 + STALE_RESTART_FRAMES - 1 and order.check(103) == "ok"


def test_sequence_gaps_count_the_messages_that_never_arrived():
    gaps = SequenceGaps()
    assert gaps.missed(1) == 0 and gaps.missed(2) == 0 and gaps.missed(5) == 2  # 3 and 4 never arrived
    assert gaps.missed(1) == 0 and gaps.missed(2) == 0  # a restarted publisher starts again: not a gap
    assert gaps.missed(None) == 0 and gaps.missed(0) == 0 and gaps.missed(2**64 - 1) == 0  # unsupported
    assert gaps.missed(4) == 1


# ---- launch file ---------------------------------------------------------------------------------
def test_launch_file_byte_compiles(repo_root, tmp_path):
    # launch/launch_ros are apt-only: the file can only be compiled here, not run.
    path = repo_root / "launch" / "skyeye_bev.launch.py"
    py_compile.compile(str(path), cfile=str(tmp_path / "l.pyc"), doraise=True)
    assert (tmp_path / "l.pyc").stat().st_size > 0
    text = path.read_text()
    # it starts the console script of setup.py with the shipped parameter file
    assert "skyeye_bev_node" in text and "skyeye_bev.yaml" in text and "generate_launch_description" in text
