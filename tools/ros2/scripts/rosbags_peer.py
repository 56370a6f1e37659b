#!/usr/bin/env python3
"""An independent ROS 2 message peer for rtd-ros2's tests: rosbags' ROS 2 Jazzy typestore, not our decoder.

  hashes                     print {type: RIHS01 hash} for the types rtd speaks (rosbags' hash_rihs01)
  decode TYPE FILE           deserialize the CDR payload in FILE as TYPE, print it as JSON
  encode-trajectory          read a JointTrajectory as JSON on stdin, print its CDR (rosbags' serializer) as hex

Exit 3 when rosbags is missing (the Rust test skips outside CI and fails under CI).
"""
import json
import struct
import sys

try:
    import numpy as np
    from rosbags.typesys import Stores, get_typestore
except ImportError as e:  # pragma: no cover
    print(f"rosbags missing: {e}", file=sys.stderr)
    sys.exit(3)

TYPES = [
    "sensor_msgs/msg/JointState",
    "trajectory_msgs/msg/JointTrajectory",
    "diagnostic_msgs/msg/DiagnosticArray",
]

ts = get_typestore(Stores.ROS2_JAZZY)


def bits(x):
    """A float as its IEEE 754 bit pattern (an unsigned integer), so that JSON carries it exactly."""
    return struct.unpack("<Q", struct.pack("<d", x))[0]


def plain(value):
    """A rosbags message as JSON-able Python values."""
    if isinstance(value, np.ndarray):
        return [bits(float(x)) for x in value]
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if hasattr(value, "__dataclass_fields__"):
        return {k: plain(getattr(value, k)) for k in value.__dataclass_fields__ if k != "__msgtype__"}
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        return bits(float(value))
    return value


def main(argv):
    if argv[1:2] == ["hashes"]:
        print(json.dumps({t: ts.hash_rihs01(t) for t in TYPES}))
    elif argv[1:2] == ["decode"]:
        typename, path = argv[2], argv[3]
        with open(path, "rb") as f:
            raw = f.read()
        print(json.dumps(plain(ts.deserialize_cdr(raw, typename))))
    elif argv[1:2] == ["encode-trajectory"]:
        spec = json.load(sys.stdin)
        Time = ts.types["builtin_interfaces/msg/Time"]
        Duration = ts.types["builtin_interfaces/msg/Duration"]
        Header = ts.types["std_msgs/msg/Header"]
        Point = ts.types["trajectory_msgs/msg/JointTrajectoryPoint"]
        Traj = ts.types["trajectory_msgs/msg/JointTrajectory"]
        f64 = lambda xs: np.array(xs, dtype=np.float64)  # noqa: E731
        msg = Traj(
            header=Header(stamp=Time(sec=spec["stamp"][0], nanosec=spec["stamp"][1]), frame_id=spec["frame_id"]),
            joint_names=spec["joint_names"],
            points=[
                Point(
                    positions=f64(p["positions"]),
                    velocities=f64(p["velocities"]),
                    accelerations=f64(p["accelerations"]),
                    effort=f64(p["effort"]),
                    time_from_start=Duration(sec=p["time"][0], nanosec=p["time"][1]),
                )
                for p in spec["points"]
            ],
        )
        print(bytes(ts.serialize_cdr(msg, "trajectory_msgs/msg/JointTrajectory")).hex())
    else:
        print(__doc__, file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
