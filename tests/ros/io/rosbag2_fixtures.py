"""Tiny bags shaped like the test bags of rosbag2's own test suite (written here, not copied).

* :func:`write_talker`: sqlite3, ``/topic`` std_msgs/String "Hello World: N" plus ``/rosout``.
* :func:`write_cdr_test`: sqlite3, a custom type (``test_msgs/msg/BasicTypes``) defined only in the bag.
* :func:`write_wbag`: MCAP, two topics of 800 messages each, all written within 2 microseconds.
* :func:`write_burst`: MCAP, 50 Imu messages with header stamps (and log times) 10 ns apart.
* :func:`write_empty_bag`: a bag with no topic and no message.
* :func:`write_service_event_bag`: MCAP with ``/chatter`` and a service-event topic whose stored
  definition is the raw ``.srv`` text, as newer rosbag2 versions record it (rosbags cannot parse it).
"""

from __future__ import annotations

from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer

from skyeye_ros.bag import typestore

T0_NS = 1_700_000_000_000_000_000

BASIC_TYPES_MSG = "bool bool_value\nbyte byte_value\nchar char_value\nfloat32 float32_value\nfloat64 float64_value\n" \
    "int8 int8_value\nuint8 uint8_value\nint16 int16_value\nuint16 uint16_value\nint32 int32_value\n" \
    "uint32 uint32_value\nint64 int64_value\nuint64 uint64_value\n"

SRV_EVENT_DEFINITION = ("=" * 80 + "\nSRV: example_interfaces/srv/AddTwoInts\n"
                        "int64 a\nint64 b\n---\nint64 sum\n")


def _string(text: str) -> bytes:
    ts = typestore()
    return ts.serialize_cdr(ts.types["std_msgs/msg/String"](data=text), "std_msgs/msg/String")


def write_talker(path: Path, count: int = 20) -> Path:
    ts = typestore()
    Log, Time = ts.types["rcl_interfaces/msg/Log"], ts.types["builtin_interfaces/msg/Time"]
    with Writer(path, version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        topic = w.add_connection("/topic", "std_msgs/msg/String", typestore=ts)
        rosout = w.add_connection("/rosout", "rcl_interfaces/msg/Log", typestore=ts)
        for i in range(count):
            t = T0_NS + i * 500_000_000  # 2 Hz, like the demo talker
            w.write(topic, t, _string(f"Hello World: {i + 1}"))
            log = Log(stamp=Time(sec=t // 10**9, nanosec=t % 10**9), level=20, name="talker",
                      msg=f"Publishing: 'Hello World: {i + 1}'", file="talker.cpp", function="operator()", line=42)
            w.write(rosout, t + 1000, ts.serialize_cdr(log, "rcl_interfaces/msg/Log"))
    return path


def write_cdr_test(path: Path, count: int = 3) -> Path:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(BASIC_TYPES_MSG, "test_msgs/msg/BasicTypes"))
    with Writer(path, version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        conn = w.add_connection("/test_topic", "test_msgs/msg/BasicTypes", msgdef=BASIC_TYPES_MSG,
                                rihs01=store.hash_rihs01("test_msgs/msg/BasicTypes"))
        Basic = store.types["test_msgs/msg/BasicTypes"]
        for i in range(count):
            msg = Basic(bool_value=True, byte_value=1, char_value=65 + i, float32_value=1.5, float64_value=2.25,
                        int8_value=-8, uint8_value=8, int16_value=-16, uint16_value=16, int32_value=-32,
                        uint32_value=32, int64_value=-64 - i, uint64_value=64)
            w.write(conn, T0_NS + i * 100_000_000, store.serialize_cdr(msg, "test_msgs/msg/BasicTypes"))
    return path


def write_wbag(path: Path, per_topic: int = 800) -> Path:
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        a = w.add_connection("/AAA", "std_msgs/msg/String", typestore=typestore())
        b = w.add_connection("/BBB", "std_msgs/msg/String", typestore=typestore())
        for i in range(per_topic):
            t = T0_NS + (2 * i * 2000) // (2 * per_topic)  # 800 messages per topic within 2 us
            w.write(a, t, _string(f"a {i}"))
            w.write(b, t, _string(f"b {i}"))
    return path


def write_burst(path: Path, count: int = 50, step_ns: int = 10) -> Path:
    ts = typestore()
    Imu, Header, Time = (ts.types[n] for n in ("sensor_msgs/msg/Imu", "std_msgs/msg/Header",
                                                 "builtin_interfaces/msg/Time"))
    template = ts.types["sensor_msgs/msg/Imu"]
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/imu", "sensor_msgs/msg/Imu", typestore=ts)
        import numpy as np

        Q, V = ts.types["geometry_msgs/msg/Quaternion"], ts.types["geometry_msgs/msg/Vector3"]
        for i in range(count):
            t = T0_NS + i * step_ns
            msg = Imu(header=Header(stamp=Time(sec=t // 10**9, nanosec=t % 10**9), frame_id="imu"),
                      orientation=Q(x=0.0, y=0.0, z=0.0, w=1.0), orientation_covariance=np.zeros(9),
                      angular_velocity=V(x=0.0, y=0.0, z=0.0), angular_velocity_covariance=np.zeros(9),
                      linear_acceleration=V(x=0.0, y=0.0, z=9.81), linear_acceleration_covariance=np.zeros(9))
            w.write(conn, t, ts.serialize_cdr(msg, template.__msgtype__))
    return path


def write_empty_bag(path: Path) -> Path:
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP):
        pass
    return path


def write_service_event_bag(path: Path, chatter: int = 5) -> Path:
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/chatter", "std_msgs/msg/String", typestore=typestore())
        s = w.add_connection("/add_two_ints/_service_event", "example_interfaces/srv/AddTwoInts_Event",
                             msgdef=SRV_EVENT_DEFINITION, rihs01="RIHS01_" + "1" * 64)
        for i in range(chatter):
            w.write(c, T0_NS + i * 100_000_000, _string(f"hello {i}"))
        w.write(s, T0_NS + 50_000_000, b"\x00\x01\x00\x00" + bytes(64))
    return path


def write_only_service_events(path: Path) -> Path:
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        s = w.add_connection("/add_two_ints/_service_event", "example_interfaces/srv/AddTwoInts_Event",
                             msgdef=SRV_EVENT_DEFINITION, rihs01="RIHS01_" + "1" * 64)
        w.write(s, T0_NS, b"\x00\x01\x00\x00" + bytes(64))
    return path


def write_chunked(path: Path, count: int = 30, payload: int = 100_000) -> Path:
    """MCAP of ``count`` large String messages: several 1 MB chunks, to cut mid-file."""
    import random

    from skyeye_ros.bag import BagWriter

    rng = random.Random(0)
    with BagWriter(path) as w:
        for i in range(count):
            text = rng.randbytes(payload // 2).hex()
            w.write("/big", "std_msgs/msg/String", typestore().types["std_msgs/msg/String"](data=text),
                    T0_NS + i * 100_000_000)
    return path
