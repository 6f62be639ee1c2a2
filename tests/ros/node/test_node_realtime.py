"""A camera faster than the model (30 Hz into ~100 ms, 10 Hz into ~150 ms): outputs stay fresh (latest slot,
never a queue), every frame not run is counted with its reason (``busy``), the node reports its latency and
model-time percentiles, and the QoS of every endpoint is what the design says."""

from __future__ import annotations

import queue
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from node_harness import Probe, image_msg, info_msg, stamp, stamp_ns  # noqa: E402
from node_models import TEST_IMAGE_WH, make_known_model, make_slow_model  # noqa: E402
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy  # noqa: E402

from skyeye_core.geometry import make_K  # noqa: E402

W, H = TEST_IMAGE_WH
K_TEST = make_K(40.0, 40.0, 31.5, 15.5)
BASE_SEC = 1000


# The model is at least 3 camera periods long: its run time is calibrated once, and a VM's speed was seen to change
# by 1.5x within minutes (benchmarks/RESULTS.md, "Issue 19 on idle cores"), which took a 1.5-period model below one
# period on a clean-clone run (no busy drop at all).
@pytest.mark.parametrize(("RATE_HZ", "NUM_FRAMES", "target_ms"), [(30.0, 90, 100.0), (10.0, 40, 300.0)],
                         ids=["30hz_100ms", "10hz_300ms"])
def test_a_camera_faster_than_the_model_gives_bounded_lag_and_counts_dropped_frames(ros, tmp_path, RATE_HZ,
                                                                                    NUM_FRAMES, target_ms):
    model, model_ms = make_slow_model(tmp_path / "slow.onnx", target_ms=target_ms)
    ns = ros.namespace("realtime")
    node = ros.bev_node(ns, {"model": str(model), "num_threads": 1, "diagnostics_period_s": 0.5})
    probe = Probe(ros, ns, node.get_fully_qualified_name())
    try:
        probe.wait_connected()
        rgb = np.random.default_rng(0).integers(0, 255, (H, W, 3), dtype=np.uint8)
        sent_at = []
        t0 = time.monotonic()
        for i in range(NUM_FRAMES):
            delay = t0 + i / RATE_HZ - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            t = stamp(BASE_SEC + i)
            probe.send(image_msg(rgb, t), info_msg(K_TEST, (W, H), t))
            sent_at.append(time.monotonic())
        # Drain: wait until no grid has arrived for 1.5 s (bounded).
        outputs = []
        end = time.monotonic() + 20.0
        while time.monotonic() < end:
            try:
                recv_t, msg = probe.semantic.get(timeout=1.5)
            except queue.Empty:
                break
            outputs.append((recv_t, stamp_ns(msg.header.stamp) // 1_000_000_000 - BASE_SEC))
        during = [(r, i) for r, i in outputs if r <= sent_at[-1]]
        assert len(during) >= 5, f"only {len(during)} outputs while publishing (model {model_ms:.0f} ms)"
        idx = [i for _, i in outputs]
        assert idx == sorted(set(idx)), "outputs must never go back in time or repeat"

        # Lag in frames = frames already sent when the output arrived minus the output's frame.
        # With the latest slot it is at most the frames sent since the previous output (+ slack
        # for callback scheduling); a queue would make it grow by ~2 frames per output.
        lags, bounds = [], []
        for k in range(1, len(during)):
            r, i = during[k]
            sent_before = sum(1 for s in sent_at if s <= r) - 1
            lags.append(sent_before - i)
            bounds.append((r - during[k - 1][0]) * RATE_HZ + 8)
        assert all(lag <= b for lag, b in zip(lags, bounds)), (model_ms, list(zip(lags, [round(b, 1) for b in bounds])))
        third = max(1, len(lags) // 3)
        assert np.mean(lags[-third:]) <= np.mean(lags[:third]) + 8, f"lag grows over time: {lags}"

        # The node's own report once every frame is accounted for: each one published or dropped with a reason.
        # (A frame the DDS queue lost while the executor was held up on a loaded box never reached the callback:
        # the node counts it from the publication sequence numbers, in frames_lost_before_node.)
        diag = probe.latest_diagnostics(lambda d: d["frames_in_flight"] == "0" and int(d["frames_received"])
                                        + int(d["frames_lost_before_node"]) == NUM_FRAMES)
        assert int(diag["frames_published"]) == len(outputs)
        assert int(diag["frames_published"]) + int(diag["frames_dropped"]) == int(diag["frames_received"])
        assert int(diag["frames_dropped_busy"]) > 0, "a camera faster than the model must drop frames as busy"
        assert int(diag["frames_dropped"]) == int(diag["frames_dropped_busy"])  # nothing stale, nothing rejected
        for key in ("latency_p50_ms", "latency_p95_ms", "inference_p50_ms", "inference_p95_ms"):
            assert float(diag[key]) > 0.0, key
        assert float(diag["latency_p95_ms"]) >= float(diag["latency_p50_ms"])
        assert float(diag["inference_p50_ms"]) >= 0.3 * model_ms  # the model time, measured in the worker
        s = node.stats
        assert s.accounted() and s.processed == len(outputs)
    finally:
        probe.destroy(ros)
        ros.remove(node)


def test_endpoint_qos_matches_the_design(ros, tmp_path):
    ns = ros.namespace("qos")
    node = ros.bev_node(ns, {"model": str(make_known_model(tmp_path / "k.onnx")), "num_threads": 1})
    probe = Probe(ros, ns, node.get_fully_qualified_name())
    try:
        probe.wait_connected()
        look = probe.node
        subs = {i.node_name: i.qos_profile for i in look.get_subscriptions_info_by_topic(f"{ns}/image")}
        assert subs["skyeye_bev"].reliability == ReliabilityPolicy.BEST_EFFORT
        info = {i.node_name: i.qos_profile for i in look.get_subscriptions_info_by_topic(f"{ns}/camera_info")}
        assert info["skyeye_bev"].reliability == ReliabilityPolicy.BEST_EFFORT
        for topic in ("bev/semantic_grid", "bev/occupancy_grid"):
            pubs = [i.qos_profile for i in look.get_publishers_info_by_topic(f"{ns}/{topic}")]
            assert pubs and pubs[0].reliability == ReliabilityPolicy.RELIABLE
            assert pubs[0].durability == DurabilityPolicy.TRANSIENT_LOCAL
        color = [i.qos_profile for i in look.get_publishers_info_by_topic(f"{ns}/bev/color")]
        assert color[0].reliability == ReliabilityPolicy.RELIABLE and color[0].durability == DurabilityPolicy.VOLATILE
        # QoS overrides are declared for the inputs (read-only parameters, set at start-up).
        assert node.has_parameter(f"qos_overrides.{ns}/image.subscription.reliability")
    finally:
        probe.destroy(ros)
        ros.remove(node)
