"""A DRIVE session's ROS1 bag: `/cam0/image_raw` header stamps, `/imu0` samples and `/tf0` camera
poses, read with `rosbags`.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from app.benchmarks.errors import ImportFailed
from app.scoring.trajectory import Trajectory
from app.scoring.types import FloatArray, IntArray

CAMERA_TOPIC = "/cam0/image_raw"
IMU_TOPIC = "/imu0"
TF_TOPIC = "/tf0"


@dataclass(frozen=True, eq=False)
class BagContents:
    """What the importer uses of a session's ROS1 bag (times are header stamps, int64 ns)."""

    image_t_ns: IntArray
    imu_t_ns: IntArray
    imu: FloatArray  # (M, 6) wx wy wz ax ay az
    tf: Trajectory | None  # /tf0 camera poses T_EC


def _stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def read_bag(path: Path) -> BagContents:
    """Read `/cam0/image_raw` stamps, `/imu0` and `/tf0` from a ROS1 bag with `rosbags`."""
    from rosbags.rosbag1 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    typestore = get_typestore(Stores.ROS1_NOETIC)
    images: list[int] = []
    imu_t: list[int] = []
    imu: list[tuple[float, ...]] = []
    tf_t: list[int] = []
    tf_p: list[tuple[float, float, float]] = []
    tf_q: list[tuple[float, float, float, float]] = []
    try:
        with Reader(path) as reader:
            wanted = [c for c in reader.connections if c.topic in (CAMERA_TOPIC, IMU_TOPIC, TF_TOPIC)]
            for conn in wanted:
                if conn.msgtype not in typestore.types and conn.msgdef.data:
                    typestore.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
            for conn, _, raw in reader.messages(connections=wanted):
                if conn.topic == CAMERA_TOPIC:
                    # Every stamped message starts with std_msgs/Header: seq, sec, nsec (uint32 LE);
                    # reading it from the bytes avoids decoding each image.
                    sec = int.from_bytes(raw[4:8], "little")
                    nsec = int.from_bytes(raw[8:12], "little")
                    images.append(sec * 1_000_000_000 + nsec)
                    continue
                msg: Any = typestore.deserialize_ros1(raw, conn.msgtype)
                if conn.topic == IMU_TOPIC:
                    w, a = msg.angular_velocity, msg.linear_acceleration
                    imu_t.append(_stamp_ns(msg.header.stamp))
                    imu.append((w.x, w.y, w.z, a.x, a.y, a.z))
                    continue
                for stamp, p, q in _poses_of(msg, conn.msgtype, path):
                    tf_t.append(stamp)
                    tf_p.append(p)
                    tf_q.append(q)
    except ImportFailed:
        raise
    except Exception as exc:  # rosbags raises several unrelated types for damaged bags
        raise ImportFailed(f"{path}: not a readable ROS1 bag ({type(exc).__name__}: {exc})") from None
    tf = None
    if tf_t:
        order = np.argsort(np.asarray(tf_t, dtype=np.int64), kind="stable")
        t_ns = np.asarray(tf_t, dtype=np.int64)[order]
        keep = np.concatenate([[True], np.diff(t_ns) > 0])  # repeated stamps: first wins
        tf = Trajectory.create(
            t_ns[keep], np.asarray(tf_p)[order][keep], _unit(np.asarray(tf_q)[order][keep], path)
        )
    return BagContents(
        image_t_ns=np.unique(np.asarray(images, dtype=np.int64)),
        imu_t_ns=np.asarray(imu_t, dtype=np.int64),
        imu=np.asarray(imu, dtype=np.float64).reshape(-1, 6),
        tf=tf,
    )


def _unit(q: FloatArray, path: Path) -> FloatArray:
    norm = np.linalg.norm(q, axis=1)
    if np.any(np.abs(norm - 1.0) > 1e-3):
        raise ImportFailed(f"{path}: {TF_TOPIC} holds quaternions that are not unit length")
    out: FloatArray = q / norm[:, None]
    return out


def _poses_of(
    msg: Any, msgtype: str, path: Path
) -> Iterable[tuple[int, tuple[float, float, float], tuple[float, float, float, float]]]:
    if msgtype.endswith("TFMessage"):
        for item in msg.transforms:
            yield from _poses_of(item, "geometry_msgs/msg/TransformStamped", path)
    elif msgtype.endswith("TransformStamped"):
        t, r = msg.transform.translation, msg.transform.rotation
        yield _stamp_ns(msg.header.stamp), (t.x, t.y, t.z), (r.x, r.y, r.z, r.w)
    elif msgtype.endswith("PoseStamped"):
        p, q = msg.pose.position, msg.pose.orientation
        yield _stamp_ns(msg.header.stamp), (p.x, p.y, p.z), (q.x, q.y, q.z, q.w)
    elif msgtype.endswith("Odometry"):
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        yield _stamp_ns(msg.header.stamp), (p.x, p.y, p.z), (q.x, q.y, q.z, q.w)
    else:
        raise ImportFailed(f"{path}: {TF_TOPIC} has message type {msgtype}, expected tf or pose messages")
