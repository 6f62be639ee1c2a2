"""In-process rclpy test harness for the skyeye_bev node (real rclpy + Fast DDS, localhost only).

One rclpy context per test module (:class:`RosHarness`), one background executor thread spinning
every node of that context, and a :class:`Probe` node per test that plays the camera driver
(publishes Image / CompressedImage / CameraInfo) and the consumer (collects every output into
queues). Each test uses its own namespace so tests never see each other's topics; /diagnostics
is global, so diagnostics are filtered by the node's fully qualified name. Every wait is bounded.
"""

from __future__ import annotations

import queue
import sys
import threading
import time
from collections.abc import Callable

import cv2
import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import OccupancyGrid
from rclpy.context import Context
from rclpy.exceptions import InvalidHandle
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, CompressedImage, Image

from skyeye_ros.node.bev_node import SkyEyeBevNode

WAIT_S = 20.0  # generous: the machine is shared and loaded


def stamp(sec: int, nanosec: int = 0) -> Time:
    return Time(sec=sec, nanosec=nanosec)


def stamp_ns(t: Time) -> int:
    return t.sec * 1_000_000_000 + t.nanosec


def image_msg(rgb: np.ndarray, t: Time, frame_id: str = "camera_optical_frame", encoding: str = "rgb8") -> Image:
    """A sensor_msgs/Image built by hand (test data; no conversion library involved)."""
    h, w = rgb.shape[:2]
    data = np.ascontiguousarray(rgb).tobytes()
    msg = Image(height=h, width=w, encoding=encoding, is_bigendian=0, step=len(data) // h, data=data)
    msg.header.stamp = t
    msg.header.frame_id = frame_id
    return msg


def compressed_msg(rgb: np.ndarray, t: Time, frame_id: str = "camera_optical_frame") -> CompressedImage:
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 95])
    assert ok
    msg = CompressedImage(format="rgb8; jpeg compressed bgr8", data=buf.tobytes())
    msg.header.stamp = t
    msg.header.frame_id = frame_id
    return msg


def info_msg(K: np.ndarray, wh: tuple[int, int], t: Time, frame_id: str = "camera_optical_frame") -> CameraInfo:
    K = np.asarray(K, dtype=np.float64)
    P = np.zeros((3, 4))
    P[:, :3] = K
    msg = CameraInfo(width=wh[0], height=wh[1], distortion_model="plumb_bob", d=[0.0] * 5,
                     k=K.ravel().tolist(), r=np.eye(3).ravel().tolist(), p=P.ravel().tolist())
    msg.header.stamp = t
    msg.header.frame_id = frame_id
    return msg


def wait_until(pred: Callable[[], bool], timeout_s: float = WAIT_S, poll_s: float = 0.02) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(poll_s)
    return pred()


class Probe:
    """Camera driver + consumer in one node, under ``namespace``."""

    def __init__(self, harness: RosHarness, namespace: str, bev_fqn: str, topics: dict | None = None) -> None:
        self.node = Node("probe", namespace=namespace, context=harness.context)
        t = {"image": "image", "camera_info": "camera_info", **(topics or {})}
        self.bev_fqn = bev_fqn
        sensor = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)  # reliable pub -> best-effort sub works
        self.pub_image = self.node.create_publisher(Image, t["image"], sensor)
        self.pub_compressed = self.node.create_publisher(CompressedImage, t["image"] + "/compressed", sensor)
        self.pub_info = self.node.create_publisher(CameraInfo, t["camera_info"], sensor)
        grid_qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.semantic: queue.Queue[tuple[float, OccupancyGrid]] = queue.Queue()
        self.occupancy: queue.Queue[tuple[float, OccupancyGrid]] = queue.Queue()
        self.color: queue.Queue[tuple[float, Image]] = queue.Queue()
        self.diagnostics: queue.Queue[tuple[float, object]] = queue.Queue()
        self.node.create_subscription(OccupancyGrid, "bev/semantic_grid", self._put(self.semantic), grid_qos)
        self.node.create_subscription(OccupancyGrid, "bev/occupancy_grid", self._put(self.occupancy), grid_qos)
        self.node.create_subscription(Image, "bev/color", self._put(self.color), QoSProfile(depth=50))
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, QoSProfile(depth=50))
        harness.executor.add_node(self.node)

    @staticmethod
    def _put(q: queue.Queue):
        return lambda msg: q.put((time.monotonic(), msg))

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.hardware_id == self.bev_fqn:
                self.diagnostics.put((time.monotonic(), status))

    def wait_connected(self, compressed: bool = False, info: bool = True) -> None:
        pub = self.pub_compressed if compressed else self.pub_image
        assert wait_until(lambda: pub.get_subscription_count() >= 1), "the node never subscribed to the image topic"
        if info:
            assert wait_until(lambda: self.pub_info.get_subscription_count() >= 1), "no camera_info subscription"

    def send(self, img_msg, info: CameraInfo | None = None) -> None:
        """Publish CameraInfo first (the node waits for it anyway), then the image."""
        if info is not None:
            self.pub_info.publish(info)
        if isinstance(img_msg, CompressedImage):
            self.pub_compressed.publish(img_msg)
        else:
            self.pub_image.publish(img_msg)

    def request(self, img_msg, info: CameraInfo | None = None, timeout_s: float = WAIT_S,
                resend_s: float = 1.0) -> OccupancyGrid:
        """Send a frame (again every ``resend_s``: inputs are best effort) until its semantic grid arrives."""
        want = stamp_ns(img_msg.header.stamp)
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            self.send(img_msg, info)
            got = self.wait_grid(want, min(resend_s, max(0.0, end - time.monotonic())))
            if got is not None:
                return got
        raise AssertionError(f"no semantic grid with stamp {want} within {timeout_s} s")

    def wait_grid(self, want_ns: int, timeout_s: float, q: queue.Queue | None = None):
        q = self.semantic if q is None else q
        end = time.monotonic() + timeout_s
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return None
            try:
                _, msg = q.get(timeout=left)
            except queue.Empty:
                return None
            if stamp_ns(msg.header.stamp) == want_ns:
                return msg

    def latest_diagnostics(self, pred: Callable[[dict], bool], timeout_s: float = WAIT_S) -> dict:
        """Key/values of the first diagnostics status (from now on) for which ``pred`` holds."""
        end = time.monotonic() + timeout_s
        last = None
        while time.monotonic() < end:
            try:
                _, status = self.diagnostics.get(timeout=max(0.01, end - time.monotonic()))
            except queue.Empty:
                break
            last = {kv.key: kv.value for kv in status.values}
            last["_level"] = status.level
            last["_message"] = status.message
            if pred(last):
                return last
        raise AssertionError(f"no matching diagnostics within {timeout_s} s; last: {last}")

    def destroy(self, harness: RosHarness) -> None:
        harness.executor.remove_node(self.node)
        self.node.destroy_node()


class RosHarness:
    """One rclpy context + a background executor thread (module scoped)."""

    def __init__(self) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.spin_errors: list[str] = []
        self.unexpected_errors: list[str] = []
        self._thread = threading.Thread(target=self._spin, name="test-executor", daemon=True)
        self._thread.start()
        self._count = 0

    def _spin(self) -> None:
        """Spin until the context shuts down, surviving an exception of one spin.

        A test thread that destroys a subscription or timer (a lifecycle transition called directly, not through
        the node's services) while this thread is between its wait and the dispatch makes rclpy's executor raise
        ``InvalidHandle`` for the destroyed entity. Ending the thread there (as an earlier version did) left every
        later wait of the module to time out with no reason given. ``InvalidHandle`` is recorded in
        ``spin_errors`` and spinning goes on; anything else (a callback that raised: the node's callbacks catch
        their own errors, so that is a bug) is also recorded in ``unexpected_errors``, which fails the module's
        teardown (``conftest.ros``).
        """
        while self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception as exc:  # noqa: BLE001 - see the docstring
                if not self.context.ok():
                    break
                what = f"{type(exc).__name__}: {exc}"
                self.spin_errors.append(what)
                if not isinstance(exc, InvalidHandle):
                    self.unexpected_errors.append(what)
                    time.sleep(0.01)  # an error that repeats every spin must not spin hot
                print(f"test-executor: spin_once raised {what} (spinning on)", file=sys.stderr)

    def namespace(self, tag: str) -> str:
        self._count += 1
        return f"/t{self._count}_{tag}"

    def bev_node(self, namespace: str, params: dict, start: bool = True) -> SkyEyeBevNode:
        overrides = [Parameter(k, value=v) for k, v in params.items()]
        node = SkyEyeBevNode(namespace=namespace, context=self.context, parameter_overrides=overrides)
        self.executor.add_node(node)
        if start:
            assert node.start(), "the node failed to configure/activate"
        return node

    def remove(self, node) -> None:
        self.executor.remove_node(node)
        node.destroy_node()

    def close(self) -> None:
        rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=5.0)
        self.executor.shutdown(timeout_sec=1.0)
