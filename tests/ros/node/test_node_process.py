"""The ``skyeye_bev_node`` console script in a child process: starts from the parameter file
with remapped camera topics, serves frames, stops cleanly on SIGINT; refuses a missing model or a
wrongly typed parameter with a one-line error and exit status 1."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from node_harness import Probe, image_msg, info_msg, stamp, stamp_ns, wait_until  # noqa: E402
from node_models import TEST_IMAGE_WH, make_known_model  # noqa: E402
from rclpy.qos import ReliabilityPolicy  # noqa: E402

from skyeye_core.geometry import make_K  # noqa: E402

W, H = TEST_IMAGE_WH


def node_command() -> list[str]:
    exe = shutil.which("skyeye_bev_node", path=os.path.dirname(sys.executable))
    return [exe] if exe else [sys.executable, "-m", "skyeye_ros.node.main"]


def run_node(args: list[str], **kw) -> subprocess.Popen:
    env = dict(os.environ, PYTHONUNBUFFERED="1", RCUTILS_LOGGING_BUFFERED_STREAM="0")
    return subprocess.Popen(node_command() + ["--ros-args", *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def test_console_script_serves_remapped_camera_topics_from_the_parameter_file(ros, repo_root, tmp_path):
    model = make_known_model(tmp_path / "known.onnx")
    ns = "/proc_serve"
    proc = run_node([
        "--params-file", str(repo_root / "msg_configs" / "skyeye_bev.yaml"),
        "-p", f"model:={model}", "-p", "num_threads:=1",
        "-r", f"__ns:={ns}",
        "-r", f"image:={ns}/camera/image_raw", "-r", f"camera_info:={ns}/camera/camera_info",
        # A reliable-only subscription through the standard QoS override parameters.
        "-p", f"qos_overrides.{ns}/camera/image_raw.subscription.reliability:=reliable",
    ])
    probe = Probe(ros, ns, f"{ns}/skyeye_bev", topics={"image": "camera/image_raw", "camera_info": "camera/camera_info"})
    try:
        assert wait_until(lambda: probe.pub_image.get_subscription_count() >= 1 or proc.poll() is not None, 30.0)
        assert proc.poll() is None, proc.communicate()[1]
        subs = probe.node.get_subscriptions_info_by_topic(f"{ns}/camera/image_raw")
        assert subs[0].qos_profile.reliability == ReliabilityPolicy.RELIABLE  # the override took effect
        probe.wait_connected()
        t = stamp(42, 7)
        rgb = np.zeros((H, W, 3), np.uint8)
        grid = probe.request(image_msg(rgb, t), info_msg(make_K(40.0, 40.0, 31.5, 15.5), (W, H), t), timeout_s=30.0)
        assert stamp_ns(grid.header.stamp) == stamp_ns(t)
        assert grid.info.width * grid.info.height == len(grid.data)
    finally:
        probe.destroy(ros)
        proc.send_signal(signal.SIGINT)
        try:
            out, err = proc.communicate(timeout=20.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
    assert proc.returncode == 0, err[-2000:]
    assert "active: subscribed to /proc_serve/camera/image_raw" in err + out


@pytest.mark.parametrize(
    "args, words",
    [
        (["-p", "model:=/nonexistent/skyeye.onnx"], "file not found"),
        (["-p", "model:=m.onnx", "-p", "camera_height:=1"], "camera_height"),
    ],
)
def test_console_script_refuses_bad_start_up_with_exit_status_1(args, words):
    proc = run_node(args)
    try:
        out, err = proc.communicate(timeout=60.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        pytest.fail(f"the node did not exit: {err[-2000:]}")
    assert proc.returncode == 1
    assert words in err + out
    assert "Traceback" not in err
