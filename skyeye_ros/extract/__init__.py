"""Bags -> extract directory (``skyeye extract``): the bag-reading side of :mod:`skyeye_core.data`.

Never imports rclpy (reads bags with :mod:`skyeye_ros.bag`).
"""

from .run import ExtractResult, extract, merge

__all__ = ["extract", "merge", "ExtractResult"]
