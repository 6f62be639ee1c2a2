"""The live ROS 2 node ``skyeye_bev`` (the only package of SkyEye that imports rclpy).

Modules, one job each:

* :mod:`.params`: declared, described and validated parameters -> a frozen ``NodeParams``.
* :mod:`.rejects`: why a frame was rejected, and a per-reason throttled error log.
* :mod:`.inputs`: Image / CompressedImage / CameraInfo messages -> frames and intrinsics.
* :mod:`.sync`: CameraInfo cache keyed by stamp (``exact`` | ``latest`` matching).
* :mod:`.slot`: the one-slot latest-frame buffer and the worker thread.
* :mod:`.preprocess`: resize to the model input size with rescaled intrinsics.
* :mod:`.grid_publish`: BEV result -> OccupancyGrid (semantic, cost) and rgb8 Image messages.
* :mod:`.diagnostics`: counters, rates, latency percentiles -> ``DiagnosticArray``.
* :mod:`.bev_node`: the lifecycle node wiring them together.
* :mod:`.main`: ``main(args=None)`` for the ``skyeye_bev_node`` console script.

Only :mod:`.bev_node`, :mod:`.params`, :mod:`.grid_publish`, :mod:`.diagnostics` and
:mod:`.main` import rclpy or message packages; the others are plain Python.
"""
