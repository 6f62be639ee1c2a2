"""``--through-node``: play a bag into a live ``skyeye_bev_node`` over real DDS and record what it publishes.

The node runs as a child process (the installed console script, else ``python -m skyeye_ros.node.main``) with
the replay's node parameter file, ``model``, ``image_transport`` and ``num_threads``, in its own namespace
``/skyeye_replay_<pid>`` and its own ``ROS_DOMAIN_ID`` (101..200, or ``SKYEYE_REPLAY_DOMAIN_ID``), discovery on
localhost. This module is the one place outside ``skyeye_ros/node`` that imports rclpy, and only inside
:func:`play_through_node` (offline replay never loads it).

Sequence: wait until discovery has matched both directions (the player's image and CameraInfo publishers see the
node's subscriptions, and the recorder's subscriptions see the node's three output publishers and /diagnostics;
the node exiting or not matching within ``timeout_s`` is an InputError naming the last line of its log); warm up
by sending the first frame, stamped 1 s before it, once a second until its ``bev/semantic_grid`` arrives (the
first inference of a session is slow; none within ``timeout_s`` = "the node never answered"); take the node's
counters once every warm-up copy is accounted for; then publish every frame's CameraInfo and image, serialised as
in the bag, at the recorded rate (frame k at ``t0 + (stamp_k - stamp_0) / rate``), record every output message raw,
and wait until the node's counters account for every frame sent.

Lossless on purpose: the node's camera subscriptions are made reliable with a deep history and its output
publishers get a deep history (``qos_overrides``). Measured cause of the old intermittent one-frame loss
(2026-12, load 9, 4 of 20 playbacks at 1x): the node's depth-1 histories. An output grid whose first DDS
transmission was lost (a loaded box) was replaced in the node's depth-1 writer history by the next frame's
before it could be resent, so the recorder never got it although the node counted it published (3 of 4); an
input image was overwritten in the depth-1 reader history while the node's executor was starved (1 of 4, the node
never saw it). With the deep histories: 0 of 20.

A frame without a semantic grid is dropped; ``LiveResult.node`` has the node's own count of why (``busy``: a newer
frame replaced it while the model ran; ``stale``; ``rejected_<reason>``), and ``unaccounted`` the frames no counter
explains (sent but never received by the node, or published but never recorded): 0 unless DDS lost them.
"""

from __future__ import annotations

import os
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from skyeye_core.errors import InputError

from .grids import COLOR_TOPIC, OCCUPANCY_TOPIC, SEMANTIC_TOPIC
from .inputs import ReplayInputs, iter_frames

__all__ = ["LiveResult", "play_through_node", "node_command", "replay_domain_id", "HISTORY_DEPTH"]

HISTORY_DEPTH = 100  # of the node's camera subscriptions and output publishers during a replay (and the player's)


@dataclass
class LiveResult:
    """What the node published during playback.

    Attributes:
        outputs: ``{stamp_ns: {bag topic: CDR bytes}}`` (bag topics ``/bev/semantic_grid`` ...).
        latency_ms: ``{stamp_ns: ms}`` from publishing the image to receiving its semantic grid.
        published: frames published (warm-up not counted); ``dropped`` = published frames without a grid.
        node: the node's counters over the playback (its ``/diagnostics`` after minus before): ``frames_received``,
            ``frames_published``, ``frames_dropped_<busy|stale|shutdown>``, ``rejected_<reason>``,
            ``frames_lost_before_node``; empty when the node published no diagnostics.
        dropped_by_reason: ``{reason: frames}`` of the dropped frames by the node's count (non-zero only).
        unaccounted: dropped frames no counter of the node explains (never received, or published but not recorded).
        wall_s: playback wall time; ``node_log``: the tail of the node's log.
    """

    outputs: dict[int, dict[str, bytes]] = field(default_factory=dict)
    latency_ms: dict[int, float] = field(default_factory=dict)
    published: int = 0
    dropped: int = 0
    node: dict[str, int] = field(default_factory=dict)
    dropped_by_reason: dict[str, int] = field(default_factory=dict)
    unaccounted: int = 0
    wall_s: float = 0.0
    node_log: str = ""


def node_command() -> list[str]:
    """The ``skyeye_bev_node`` console script next to this Python, else ``python -m skyeye_ros.node.main``."""
    exe = shutil.which("skyeye_bev_node", path=os.path.dirname(sys.executable))
    return [exe] if exe else [sys.executable, "-m", "skyeye_ros.node.main"]


def replay_domain_id() -> int:
    """ROS domain of a replay: ``SKYEYE_REPLAY_DOMAIN_ID`` or 101 + pid % 100 (tests use 1..100)."""
    env = os.environ.get("SKYEYE_REPLAY_DOMAIN_ID")
    return int(env) if env else 101 + os.getpid() % 100


def _stamp_of_cdr(raw: bytes) -> int:
    """``header.stamp`` of a CDR-serialised message whose first field is a std_msgs/Header."""
    little = raw[1] & 1
    sec, nsec = struct.unpack_from("<iI" if little else ">iI", raw, 4)
    return int(sec) * 1_000_000_000 + int(nsec)


def _with_stamp(raw: bytes, stamp_ns: int) -> bytes:
    """A copy of the CDR message ``raw`` (a std_msgs/Header first) with ``header.stamp`` = ``stamp_ns``."""
    out = bytearray(raw)
    little = raw[1] & 1
    struct.pack_into("<iI" if little else ">iI", out, 4, stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)
    return bytes(out)


# The node's counters replay reads from its /diagnostics (bev_node: "<name>: bev inference").
_COUNTERS = ("frames_received", "frames_published", "frames_dropped_busy", "frames_dropped_stale",
             "frames_dropped_shutdown", "frames_in_flight", "frames_lost_before_node")
_WARMUP_BACK_NS = 1_000_000_000  # the warm-up frame is stamped this much before the first frame


class _Diagnostics:
    """The newest counters of the node's ``bev inference`` diagnostics status (executor thread)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.values: dict[str, int] = {}
        self.count = 0

    def on_msg(self, msg) -> None:
        for status in msg.status:
            if status.name.endswith(": bev inference"):
                vals = {}
                for kv in status.values:
                    if kv.key in _COUNTERS or kv.key.startswith("rejected_"):
                        try:
                            vals[kv.key] = int(kv.value)
                        except ValueError:
                            pass
                with self.lock:
                    self.values, self.count = vals, self.count + 1

    def get(self) -> tuple[int, dict[str, int]]:
        with self.lock:
            return self.count, dict(self.values)

    def settled(self, min_received: int, after: int = 0) -> dict[str, int] | None:
        """The counters once a report newer than number ``after`` shows ``min_received`` frames, none in flight."""
        count, vals = self.get()
        if count > after and vals.get("frames_received", -1) >= min_received and vals.get("frames_in_flight") == 0:
            return vals
        return None


def _delta(after: dict[str, int], before: dict[str, int]) -> dict[str, int]:
    return {k: v - before.get(k, 0) for k, v in after.items() if k != "frames_in_flight"}


def _drop_reasons(node: dict[str, int]) -> dict[str, int]:
    """``{busy|stale|shutdown|lost_before_node|<reject reason>: frames}`` (non-zero) from the node's counter deltas."""
    out = {"lost_before_node": node["frames_lost_before_node"]} if node.get("frames_lost_before_node") else {}
    for key, n in node.items():
        for prefix in ("frames_dropped_", "rejected_"):
            if key.startswith(prefix) and n:
                out[key[len(prefix):]] = n
    return out


def _tail(path: Path, lines: int = 15) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").strip().splitlines()[-lines:])
    except OSError:
        return ""


def _last_line(text: str) -> str:
    return text.strip().splitlines()[-1] if text.strip() else "(no output)"


class _Recorder:
    """Collects raw output messages by stamp (called on the executor thread)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.outputs: dict[int, dict[str, bytes]] = {}
        self.arrival: dict[int, float] = {}

    def callback(self, topic: str):
        def on_msg(raw: bytes) -> None:
            now = time.monotonic()
            stamp = _stamp_of_cdr(raw)
            with self.lock:
                self.outputs.setdefault(stamp, {})[topic] = bytes(raw)
                if topic == SEMANTIC_TOPIC:
                    self.arrival[stamp] = now
        return on_msg

    def clear(self) -> None:
        with self.lock:
            self.outputs.clear()
            self.arrival.clear()

    def has(self, stamp: int) -> bool:
        with self.lock:
            return stamp in self.arrival


def _wait(pred, timeout_s: float, proc: subprocess.Popen, poll_s: float = 0.02) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        if proc.poll() is not None:
            return False
        time.sleep(poll_s)
    return pred()


def play_through_node(reader, inp: ReplayInputs, grid, model: str | Path, params_file: str | Path | None,
                      num_threads: int = 0, timeout_s: float = 60.0, rate: float = 1.0, max_frames: int | None = None,
                      log=print) -> LiveResult:
    """Play ``inp``'s camera stream from the open ``reader`` into a fresh node and record its outputs.

    Args:
        grid: the model grid (only for :func:`iter_frames`; images are not decoded here).
        model: the ``.onnx`` the node loads; ``params_file``: its ``--params-file`` (None: defaults).
        num_threads: the node's ``num_threads``; ``rate``: playback speed factor (1 = recorded rate).
        timeout_s: how long to wait for the node to subscribe, and again for its first answer.
    Raises:
        InputError: rclpy is missing, the node exits, never subscribes or never answers.
    """
    try:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import OccupancyGrid
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import CameraInfo, CompressedImage, Image
    except ImportError as exc:
        raise InputError(f"--through-node needs rclpy and the ROS 2 Jazzy messages ({exc}); "
                         "install the 'ros' extra or run without --through-node") from None
    if rate <= 0:
        raise InputError(f"--rate must be > 0, got {rate}")
    domain = replay_domain_id()
    ns = f"/skyeye_replay_{os.getpid()}"
    args = ["--ros-args"]
    if params_file is not None:
        args += ["--params-file", str(params_file)]
    args += ["-p", f"model:={Path(model).resolve()}", "-p", f"image_transport:={'compressed' if inp.compressed else 'raw'}",
             "-p", f"num_threads:={int(num_threads)}", "-r", f"__ns:={ns}"]
    # A recording is played losslessly (module docstring): the node's camera subscriptions reliable with a deep
    # history, its output publishers with a deep history (a reliable writer can only resend what it still holds).
    img_topic = f"{ns}/image/compressed" if inp.compressed else f"{ns}/image"
    for topic in (img_topic, f"{ns}/camera_info"):
        args += ["-p", f"qos_overrides.{topic}.subscription.reliability:=reliable",
                 "-p", f"qos_overrides.{topic}.subscription.depth:={HISTORY_DEPTH}"]
    for rel in ("bev/semantic_grid", "bev/occupancy_grid", "bev/color"):
        args += ["-p", f"qos_overrides.{ns}/{rel}.publisher.depth:={HISTORY_DEPTH}"]
    args += ["-p", "diagnostics_period_s:=0.2"]
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1", RCUTILS_LOGGING_BUFFERED_STREAM="0")
    log_file = Path(tempfile.mkstemp(prefix="skyeye_replay_node_", suffix=".log")[1])
    result = LiveResult()
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    executor = SingleThreadedExecutor(context=ctx)
    stop = threading.Event()
    spinner = None
    with open(log_file, "w") as log_fh:
        proc = subprocess.Popen(node_command() + args, env=env, stdout=log_fh, stderr=subprocess.STDOUT, text=True)
    try:
        node = Node("skyeye_replay_player", namespace=ns, context=ctx)
        qos_in = QoSProfile(depth=HISTORY_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        img_type = CompressedImage if inp.compressed else Image
        pub_img = node.create_publisher(img_type, img_topic, qos_in)
        pub_info = node.create_publisher(CameraInfo, f"{ns}/camera_info", qos_in)
        rec = _Recorder()
        diag = _Diagnostics()
        qos_out = QoSProfile(depth=HISTORY_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        rec_subs = [node.create_subscription(mtype, f"{ns}/{rel}", rec.callback(bag_topic), qos_out, raw=True)
                    for rel, bag_topic, mtype in (("bev/semantic_grid", SEMANTIC_TOPIC, OccupancyGrid),
                                                  ("bev/occupancy_grid", OCCUPANCY_TOPIC, OccupancyGrid),
                                                  ("bev/color", COLOR_TOPIC, Image))]
        rec_subs.append(node.create_subscription(DiagnosticArray, "/diagnostics", diag.on_msg, QoSProfile(depth=50)))
        executor.add_node(node)
        def spin() -> None:
            while not stop.is_set():
                executor.spin_once(timeout_sec=0.05)

        spinner = threading.Thread(target=spin, name="replay-executor", daemon=True)
        spinner.start()

        def fail(what: str) -> InputError:
            code = proc.poll()
            state = f"exited with status {code}" if code is not None else "is running"
            return InputError(f"skyeye_bev_node {what} (it {state}; last log line: {_last_line(_tail(log_file))})")

        # Discovery matched both ways before the first frame: the node's subscriptions (made at activation, after its
        # publishers) and the recorder's view of the node's publishers.
        connected = lambda: pub_img.get_subscription_count() >= 1 and pub_info.get_subscription_count() >= 1
        if not _wait(connected, timeout_s, proc):
            raise fail(f"did not subscribe to {img_topic} and {ns}/camera_info within {timeout_s:.0f} s")
        if not _wait(lambda: all(s.get_publisher_count() >= 1 for s in rec_subs), timeout_s, proc):
            raise fail(f"did not advertise bev/semantic_grid, bev/occupancy_grid, bev/color and /diagnostics "
                       f"within {timeout_s:.0f} s")
        frames = iter_frames(reader, inp, grid, decode=False, max_frames=max_frames)
        first = next(frames, None)
        if first is None:
            raise InputError(f"bag {inp.bag}: no camera frame with a CameraInfo on {inp.camera_info_topic}")
        # Warm-up: the first frame stamped 1 s earlier, so its answers never mix with the playback's.
        warm_ns = first.stamp_ns - _WARMUP_BACK_NS if first.stamp_ns >= _WARMUP_BACK_NS else first.stamp_ns
        warm_info, warm_img = _with_stamp(first.info_raw, warm_ns), _with_stamp(first.raw, warm_ns)
        end = time.monotonic() + timeout_s
        warm_sent = 0
        while not rec.has(warm_ns):
            if time.monotonic() > end or proc.poll() is not None:
                raise fail(f"never answered: no bev/semantic_grid within {timeout_s:.0f} s of the first frame")
            pub_info.publish(warm_info)
            pub_img.publish(warm_img)
            warm_sent += 1
            _wait(lambda: rec.has(warm_ns), 1.0, proc)
        log(f"replay: skyeye_bev_node answered (domain {domain}, namespace {ns}); playing "
            f"{inp.num_images} frames at {rate:g}x the recorded rate")
        # The node's counters once every warm-up copy is accounted for (the baseline of the playback's counts).
        _wait(lambda: diag.settled(warm_sent) is not None, 5.0, proc)
        base_count, before = diag.get()
        if warm_ns == first.stamp_ns:
            time.sleep(0.3)  # stamps too close to 0 to shift: let the warm-up answers arrive, then forget them
        rec.clear()
        sent: dict[int, float] = {}
        t0 = time.monotonic()
        s0 = first.stamp_ns
        for frame in [first, *frames]:
            target = t0 + (frame.stamp_ns - s0) / 1e9 / rate
            delay = target - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            pub_info.publish(frame.info_raw)
            pub_img.publish(frame.raw)
            sent[frame.stamp_ns] = time.monotonic()
            if proc.poll() is not None:
                raise fail("stopped during playback")
        result.published = len(sent)
        lat = [rec.arrival[s] - sent[s] for s in sent if s in rec.arrival]
        grace = max(3.0, 5 * float(np.percentile(lat, 95)) if lat else 3.0)
        # Done when the node has accounted for every frame sent and each grid it published has arrived (or after
        # the grace period: a node that publishes no diagnostics, or frames DDS lost).
        want = before.get("frames_received", 0) + len(sent)

        def accounted() -> bool:
            vals = diag.settled(want, base_count)
            if vals is None:
                return False
            with rec.lock:
                got = sum(1 for s in sent if s in rec.arrival)
            return got >= vals.get("frames_published", 0) - before.get("frames_published", 0)

        _wait(accounted, grace, proc)
        time.sleep(0.2)  # the occupancy grid and colour picture of the last frame
        count, after = diag.get()
        result.wall_s = time.monotonic() - t0
        with rec.lock:
            for s in sent:
                if s in rec.arrival and SEMANTIC_TOPIC in rec.outputs.get(s, {}):
                    result.outputs[s] = dict(rec.outputs[s])
                    result.latency_ms[s] = (rec.arrival[s] - sent[s]) * 1e3
        result.dropped = result.published - len(result.outputs)
        if count > base_count:
            result.node = _delta(after, before)
            result.dropped_by_reason = _drop_reasons(result.node)
            counted = sum(result.dropped_by_reason.values())
            result.unaccounted = max(0, result.dropped - counted)
        else:
            result.unaccounted = result.dropped
        if not result.outputs:
            raise fail(f"never answered during playback: none of {result.published} frames got a bev/semantic_grid")
    finally:
        stop.set()
        if spinner is not None:
            spinner.join(timeout=5.0)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=15.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        rclpy.try_shutdown(context=ctx)
        executor.shutdown(timeout_sec=1.0)
        result.node_log = _tail(log_file, 40)
        log_file.unlink(missing_ok=True)
    return result
