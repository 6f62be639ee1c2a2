"""The ``skyeye_bev`` lifecycle node: camera image + CameraInfo in, BEV semantic map out (docs/node.md).

Lifecycle (ros-conventions.md section 3.6): ``on_configure`` reads and validates the parameters, loads the model
(:class:`~skyeye_core.export.runtime.OnnxBevModel`; a missing or non-SkyEye model fails the transition with a clear
error) and creates the publishers; ``on_activate`` subscribes (best effort, depth 5, QoS overrides) and starts the
worker thread and the diagnostics timer; ``on_deactivate`` undoes this; ``on_cleanup`` drops model and publishers.

Threading (section 3.5): the subscription callbacks only convert the message and put the newest frame into a
:class:`~skyeye_ros.node.slot.LatestSlot` (a frame still waiting there is dropped as busy, an out-of-order stamp as
stale, both counted); one :class:`~skyeye_ros.node.slot.Worker` thread matches the CameraInfo, resizes, runs the
model and publishes. Every output carries the input image's stamp.
"""

from __future__ import annotations

import time

from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions

from skyeye_core.errors import InputError
from skyeye_core.geometry import level_image, levelling_angles_deg, make_K

from .diagnostics import NodeStats, diagnostic_array
from .fusion_output import NodeFusion
from .grid_publish import GridEncoder, levelling_from_params
from .inputs import Frame, frame_from_compressed, frame_from_image, intrinsics_from_camera_info
from .order import SequenceGaps, StampOrder
from .params import PARAM_SPECS, NodeParams, declare_parameters, params_from_values, validate_parameter
from .preprocess import aspect_mismatch, prepare_input
from .rejects import FrameRejected, RejectLog
from .slot import LatestSlot, Worker
from .sync import CameraIntrinsics, InfoCache

__all__ = ["SkyEyeBevNode", "SENSOR_QOS", "GRID_QOS", "COLOR_QOS"]

NODE_NAME = "skyeye_bev"
IMAGE_TOPIC = "image"
COMPRESSED_TOPIC = "image/compressed"
INFO_TOPIC = "camera_info"
SEMANTIC_TOPIC = "bev/semantic_grid"
OCCUPANCY_TOPIC = "bev/occupancy_grid"
COLOR_TOPIC = "bev/color"
FUSED_MAP_TOPIC = "bev/fused_map"
FUSED_COSTMAP_TOPIC = "bev/fused_costmap"
DIAGNOSTICS_TOPIC = "/diagnostics"

# Inputs: best effort, keep last 5 (not 1: a DDS history overwrite is silent; the callbacks hand every frame to the
# slot, which counts what it replaces and sets the latency: the worker always takes the newest frame).
SENSOR_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=5, reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
# Maps: reliable + transient_local, depth 1 (REP-2003; RViz Map display and nav2 subscribe so).
GRID_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
# Colour picture: reliable (matches reliable and best-effort subscribers), volatile.
COLOR_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
DIAGNOSTICS_QOS = QoSProfile(depth=10)
# Odometry: best effort (matches reliable publishers too), a deep queue so samples are not lost while busy.
ODOM_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=50, reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)

_SUCCESS = TransitionCallbackReturn.SUCCESS
_FAILURE = TransitionCallbackReturn.FAILURE


class SkyEyeBevNode(LifecycleNode):
    """BEV semantic mapping from one camera (see the module docstring and docs/node.md).

    Raises:
        InputError: a parameter given at start-up has the wrong type or is out of range.
    """

    def __init__(self, node_name: str = NODE_NAME, **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        declare_parameters(self)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.stats = NodeStats()
        self.params: NodeParams | None = None
        self.model = None
        self._encoder: GridEncoder | None = None
        self._slot: LatestSlot[Frame] = LatestSlot()
        self._cache = InfoCache(maxlen=10, topic=self.resolve_topic_name(INFO_TOPIC))
        self._rejects = RejectLog(self.get_logger().error, period_s=5.0)
        # A lambda: rclpy refuses two severities from one call site (RejectLog.report's).
        self._drop_log = RejectLog(lambda m: self.get_logger().warning(m), period_s=5.0, prefix="frame dropped")
        self._order = StampOrder()  # out-of-order image stamps
        self._gaps = SequenceGaps()  # images published that never reached the callback
        self._worker: Worker | None = None
        self._pubs: dict = {}
        self._subs: list = []
        self._diag_timer = None
        self._last_stamp = None
        self._warned: set = set()
        self._fusion: NodeFusion | None = None
        self._R_level = None  # levelling rotation of a pitched or rolled camera (level_camera), set on configure

    # ---- parameters ----------------------------------------------------------------
    @property
    def autostart(self) -> bool:
        return bool(self.get_parameter("autostart").value)

    def _on_set_parameters(self, changes):
        from rcl_interfaces.msg import SetParametersResult

        for p in changes:
            reason = validate_parameter(p.name, p.value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True, reason="applied at the next configure")

    # ---- lifecycle -----------------------------------------------------------------
    def start(self) -> bool:
        """Configure then activate (what ``autostart`` does); False (the reason is logged) if either fails."""
        return self.trigger_configure() == _SUCCESS and self.trigger_activate() == _SUCCESS

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import OccupancyGrid
        from sensor_msgs.msg import Image

        from skyeye_core.export.runtime import OnnxBevModel

        try:
            params = params_from_values({s.name: self.get_parameter(s.name).value for s in PARAM_SPECS})
            model = OnnxBevModel(params.model, num_threads=params.num_threads, prefer_gpu=params.prefer_gpu)
            encoder = GridEncoder(model.metadata, params)
            fusion = NodeFusion(params, encoder, self.get_logger().warning) if params.fuse else None
        except (InputError, ValueError) as exc:
            self.get_logger().error(f"cannot configure: {exc}")
            return _FAILURE
        except Exception as exc:  # noqa: BLE001 - rclpy would swallow it silently
            self.get_logger().error(f"cannot configure: unexpected {type(exc).__name__}: {exc}")
            return _FAILURE
        self.params, self.model, self._encoder, self._fusion = params, model, encoder, fusion
        self._R_level = levelling_from_params(params)
        qos_opts = QoSOverridingOptions.with_default_policies
        self._pubs["semantic"] = self.create_lifecycle_publisher(
            OccupancyGrid, SEMANTIC_TOPIC, GRID_QOS, qos_overriding_options=qos_opts())
        self._pubs["occupancy"] = self.create_lifecycle_publisher(
            OccupancyGrid, OCCUPANCY_TOPIC, GRID_QOS, qos_overriding_options=qos_opts())
        if params.publish_color:
            self._pubs["color"] = self.create_lifecycle_publisher(
                Image, COLOR_TOPIC, COLOR_QOS, qos_overriding_options=qos_opts())
        if fusion is not None:
            for key, topic in (("fused_map", FUSED_MAP_TOPIC), ("fused_costmap", FUSED_COSTMAP_TOPIC)):
                self._pubs[key] = self.create_lifecycle_publisher(
                    OccupancyGrid, topic, GRID_QOS, qos_overriding_options=qos_opts())
        self._pubs["diagnostics"] = self.create_lifecycle_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)
        self.stats.reset()
        md = model.metadata
        self.get_logger().info(
            f"model {params.model}: profile {md.profile}, input {md.image_wh[0]}x{md.image_wh[1]}, "
            f"BEV {md.grid.bev_shape_zx[0]}x{md.grid.bev_shape_zx[1]} cells of {md.grid.bev_cell_m:.4f} m, "
            f"{len(md.class_names)} classes, provider {model.provider}; output frame "
            f"{params.grid_frame or '<image optical frame>'}"
            + ("; images levelled by pitch {:+.2f} deg, roll {:+.2f} deg (camera_to_grid_frame_rpy)".format(
                *levelling_angles_deg(self._R_level)) if self._R_level is not None else "")
            + (f"; fusing with {params.odom_topic} into a {fusion.map.window.n}x{fusion.map.window.n} map in "
               f"{params.odom_frame or 'the odometry frame'}" if fusion is not None else "")
        )
        return super().on_configure(state)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        ret = super().on_activate(state)  # enables the lifecycle publishers first
        if ret != _SUCCESS:
            return ret
        try:
            topic = self._start_streaming()
        except Exception as exc:  # noqa: BLE001 - rclpy would swallow it silently
            self.get_logger().error(f"cannot activate: {type(exc).__name__}: {exc}")
            self._stop_streaming()
            super().on_deactivate(state)
            return _FAILURE
        info = f" and {self._cache.topic}" if self.params.intrinsics_source == "camera_info" else ""
        self.get_logger().info(f"active: subscribed to {topic}{info}")
        return _SUCCESS

    def _start_streaming(self) -> str:
        """Subscriptions, worker thread, diagnostics timer; returns the image topic."""
        from sensor_msgs.msg import CameraInfo, CompressedImage, Image

        p = self.params
        qos_opts = QoSOverridingOptions.with_default_policies
        if p.image_transport == "compressed":
            topic, msg_type, to_frame = self.compressed_topic(), CompressedImage, frame_from_compressed
        else:
            topic, msg_type, to_frame = self.resolve_topic_name(IMAGE_TOPIC), Image, frame_from_image
        self._subs.append(self.create_subscription(  # two arguments: rclpy passes the message info too
            msg_type, topic, lambda m, info: self._on_image(m, topic, to_frame, info), SENSOR_QOS,
            qos_overriding_options=qos_opts()))
        if p.intrinsics_source == "camera_info":
            self._subs.append(self.create_subscription(
                CameraInfo, INFO_TOPIC, self._on_camera_info, SENSOR_QOS, qos_overriding_options=qos_opts()))
        if self._fusion is not None:
            from nav_msgs.msg import Odometry

            odom_topic = self.resolve_topic_name(p.odom_topic)
            self._subs.append(self.create_subscription(
                Odometry, odom_topic, lambda m: self._fusion.on_odometry(m, odom_topic), ODOM_QOS,
                qos_overriding_options=qos_opts()))
        self._worker = Worker(self._slot, self._process, self._on_worker_error)
        self._worker.start()
        self._diag_timer = self.create_timer(p.diagnostics_period_s, self._publish_diagnostics)
        return topic

    def compressed_topic(self) -> str:
        """``<resolved image topic>/compressed`` (image_transport naming), so ``-r image:=/cam/image_raw``
        alone also moves the compressed input; an explicit ``-r image/compressed:=...`` wins."""
        from rclpy.expand_topic_name import expand_topic_name

        resolved = self.resolve_topic_name(COMPRESSED_TOPIC)
        if resolved != expand_topic_name(COMPRESSED_TOPIC, self.get_name(), self.get_namespace()):
            return resolved
        return self.resolve_topic_name(IMAGE_TOPIC) + "/compressed"

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stop_streaming()
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._release()
        return super().on_cleanup(state)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stop_streaming()
        self._release()
        return super().on_shutdown(state)

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stop_streaming()
        self._release()
        return _SUCCESS

    def destroy_node(self) -> None:
        self._stop_streaming()
        super().destroy_node()

    def _stop_streaming(self) -> None:
        for sub in self._subs:
            self.destroy_subscription(sub)
        self._subs.clear()
        if self._slot.clear():  # before the worker closes the slot, so the waiting frame is counted
            self.stats.frame_dropped("shutdown")
        self._order.reset()
        self._gaps.reset()
        if self._diag_timer is not None:
            self.destroy_timer(self._diag_timer)
            self._diag_timer = None
        if self._worker is not None:
            if not self._worker.stop(timeout_s=10.0):
                self.get_logger().warning("worker thread did not stop within 10 s")
            self._worker = None
        self._slot.clear()
        self._cache.clear()
        if self._fusion is not None:
            self._fusion.buffer.clear()

    def _release(self) -> None:
        for pub in self._pubs.values():
            self.destroy_lifecycle_publisher(pub)
        self._pubs.clear()
        self.model = None
        self._encoder = None
        self._fusion = None

    # ---- callbacks (executor thread): convert and hand over, nothing else -----------
    def _on_image(self, msg, topic: str, to_frame, info: dict | None = None) -> None:
        self.stats.frame_received()
        try:
            self._count_gap(info, topic)
            frame = to_frame(msg, topic)
        except FrameRejected as exc:
            self._reject(exc.reason, str(exc))
            return
        except Exception as exc:  # noqa: BLE001
            self._reject("internal", f"{topic}: {type(exc).__name__}: {exc}")
            return
        if self._out_of_order(frame, topic):
            return
        if self._slot.put(frame):
            self.stats.frame_dropped("busy")
            self._drop_log.report("busy", f"{topic}: a waiting frame was replaced by a newer one "
                                          "(camera faster than the model)")

    def _out_of_order(self, frame: Frame, topic: str) -> bool:
        """True (counted as ``stale``) for an image stamped before the newest one already accepted."""
        newest, verdict = self._order.newest_ns, self._order.check(frame.stamp_ns)
        back_ms = (newest - frame.stamp_ns) / 1e6 if newest is not None else 0.0
        if verdict == "stale":
            self.stats.frame_dropped("stale")
            self._drop_log.report("stale", f"{topic}: stamp {frame.stamp_ns / 1e9:.6f} is {back_ms:.1f} ms "
                                           "before the newest frame's (out of order)")
        elif verdict == "restart":
            self.get_logger().warning(f"{topic}: stamps went back {back_ms:.0f} ms for several frames; starting over")
        return verdict == "stale"

    def _count_gap(self, info: dict | None, topic: str) -> None:
        """Images published that never reached this callback; with one publisher (the numbers are per publisher)."""
        missed = self._gaps.missed(info.get("publication_sequence_number") if info else None)
        if missed and self.count_publishers(topic) <= 1:
            self.stats.messages_lost(missed)
            self._drop_log.report("lost", f"{topic}: {missed} image(s) published by the camera never reached "
                                          "the node (lost in transport or overwritten in the DDS queue)")

    def _on_camera_info(self, msg) -> None:
        self._cache.add(intrinsics_from_camera_info(msg, rectified=self.params.rectified))

    # ---- worker thread --------------------------------------------------------------
    def _process(self, frame: Frame) -> None:
        t_start, c_start = time.perf_counter(), time.thread_time()
        try:
            intr = self._intrinsics_for(frame)
            md = self.model.metadata
            h, w = frame.rgb.shape[:2]
            if aspect_mismatch((w, h), md.image_wh):
                self._warn_once(("aspect", w, h), f"image {w}x{h} has another aspect ratio than the model input "
                                                  f"{md.image_wh[0]}x{md.image_wh[1]}; it is stretched to fit")
            rgb, K = prepare_input(frame.rgb, intr.K, md.image_wh)
            rgb = level_image(rgb, K, self._R_level)
            t_model, c_model = time.perf_counter(), time.thread_time()
            try:
                result = self.model.run(rgb, K)
            except Exception as exc:  # noqa: BLE001
                raise FrameRejected("inference", f"model run failed: {type(exc).__name__}: {exc}") from None
            inference_ms = (time.perf_counter() - t_model) * 1e3
            inference_cpu_ms = (time.thread_time() - c_model) * 1e3
            try:
                msgs = self._encoder.encode(result.classes, result.confidence, frame.stamp, frame.frame_id)
            except InputError as exc:
                raise FrameRejected("inference", str(exc)) from None
            self._pubs["semantic"].publish(msgs.semantic)
            self._pubs["occupancy"].publish(msgs.occupancy)
            if msgs.color is not None:
                self._pubs["color"].publish(msgs.color)
            if self._fusion is not None:
                fused = self._fusion.fuse(result.classes, result.confidence, frame.stamp, frame.stamp_ns)
                if fused is not None:
                    self._pubs["fused_map"].publish(fused[0])
                    self._pubs["fused_costmap"].publish(fused[1])
        except FrameRejected as exc:
            self._reject(exc.reason, str(exc))
            return
        t_end, c_end = time.perf_counter(), time.thread_time()
        self._last_stamp = frame.stamp
        latency_ms = (self.get_clock().now().nanoseconds - frame.stamp_ns) / 1e6
        overhead_ms = frame.convert_ms + (t_end - t_start) * 1e3 - inference_ms
        overhead_cpu_ms = frame.convert_cpu_ms + (c_end - c_start) * 1e3 - inference_cpu_ms
        self.stats.frame_published(latency_ms, inference_ms, overhead_ms, overhead_cpu_ms)

    def _intrinsics_for(self, frame: Frame) -> CameraIntrinsics:
        p = self.params
        h, w = frame.rgb.shape[:2]
        if p.intrinsics_source == "parameters":
            return CameraIntrinsics(make_K(p.fx, p.fy, p.cx, p.cy), (w, h), frame.stamp_ns, frame.frame_id)
        intr = self._cache.lookup(frame.stamp_ns, (w, h), p.info_sync, wait_s=p.info_wait_s)
        if intr.frame_id != frame.frame_id:
            self._warn_once(("frame", intr.frame_id, frame.frame_id),
                            f"{self._cache.topic} frame_id '{intr.frame_id}' differs from the image's "
                            f"'{frame.frame_id}'; using the image's")
        return intr

    def _on_worker_error(self, exc: BaseException) -> None:
        self._reject("internal", f"{type(exc).__name__}: {exc}")

    def _reject(self, reason: str, message: str) -> None:
        self.stats.frame_rejected(reason, message)
        self._rejects.report(reason, message)

    def _warn_once(self, key, message: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self.get_logger().warning(message)

    # ---- diagnostics (timer, executor thread) ----------------------------------------
    def _publish_diagnostics(self) -> None:
        pub = self._pubs.get("diagnostics")
        if pub is None or self.model is None:
            return
        p = self.params
        snap = self.stats.snapshot(extra={
            "provider": self.model.provider,
            "model": p.model,
            "profile": self.model.metadata.profile,
            "image_transport": p.image_transport,
            "info_sync": p.info_sync if p.intrinsics_source == "camera_info" else "parameters",
        })
        stamp = self._last_stamp if self._last_stamp is not None else self.get_clock().now().to_msg()
        extra = ()
        if self._fusion is not None:
            extra = ((f"{self.get_name()}: fusion", *self._fusion.snapshot()),)
        pub.publish(diagnostic_array(snap, f"{self.get_name()}: bev inference", self.get_fully_qualified_name(), stamp,
                                     extra))
