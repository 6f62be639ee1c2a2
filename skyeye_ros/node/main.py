"""``skyeye_bev_node``: run the ``skyeye_bev`` lifecycle node.

    skyeye_bev_node --ros-args --params-file msg_configs/skyeye_bev.yaml -p model:=model.onnx \\
        -r image:=/camera/image_raw -r camera_info:=/camera/camera_info

With ``autostart`` (default true) the node configures and activates itself; if that fails
(missing or non-SkyEye model, invalid parameters) it logs why and exits with status 1.
With ``autostart:=false`` it waits unconfigured for a lifecycle manager.
"""

from __future__ import annotations

import sys

__all__ = ["main"]


def main(args: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from skyeye_core.errors import InputError

    from .bev_node import SkyEyeBevNode

    rclpy.init(args=args)
    node = None
    try:
        try:
            node = SkyEyeBevNode()
        except InputError as exc:
            print(f"skyeye_bev_node: error: {exc}", file=sys.stderr)
            return 1
        if node.autostart and not node.start():
            node.get_logger().error("autostart failed (see above): exiting with status 1")
            return 1
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
