"""rosbag2 / ROS 1 bag reading and writing with rosbags (never imports rclpy).

* :func:`typestore`: the Jazzy typestore.
* :class:`BagWriter`: MCAP + zstd chunk compression, rosbag2 version 9, atomic rename on close.
* :class:`BagReader`: one or more bags as one stream; :func:`header_stamp_ns`.
* :func:`open_bag`: a BagReader, or a :class:`SalvageReader` for a damaged MCAP file.
* :class:`TopicMap`, :func:`load_topic_map`: which topic plays which role.
* :mod:`.messages`: builders of rosbags message objects; :mod:`.tf`: static transforms.
* :func:`bag_info`: the summary ``skyeye info`` prints.
"""

from . import messages
from .info import bag_info
from .reader import BagReader, SkippedTopic, TopicInfo, header_stamp_ns, resolve_bag_path
from .salvage import SalvageReader, is_salvageable, open_bag
from .tf import lookup_transform, static_transforms
from .topics import ROLE_MSGTYPES, ROLES, TopicMap, default_topic_map_path, load_topic_map
from .typestore import typestore
from .writer import BagWriter

__all__ = [
    "typestore",
    "messages",
    "BagWriter",
    "BagReader",
    "TopicInfo",
    "SkippedTopic",
    "header_stamp_ns",
    "resolve_bag_path",
    "SalvageReader",
    "is_salvageable",
    "open_bag",
    "TopicMap",
    "ROLES",
    "ROLE_MSGTYPES",
    "load_topic_map",
    "default_topic_map_path",
    "static_transforms",
    "lookup_transform",
    "bag_info",
]
