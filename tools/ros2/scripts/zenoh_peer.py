#!/usr/bin/env python3
"""A ROS 2 peer on Zenoh for rtd-ros2's tests, written from rmw_zenoh's docs/design.md, not from our code: the
`eclipse-zenoh` package for the session and rosbags' ROS 2 Jazzy typestore for the messages and type hashes.

  joint-states EP DOMAIN COUNT TIMEOUT   print COUNT /joint_states messages (JSON lines: the message, its
                                          attachment's sequence, timestamp and GID length, its key expression)
  diagnostics EP DOMAIN COUNT TIMEOUT    the same for /diagnostics
  tokens EP DOMAIN                       print the liveliness tokens under @ros2_lv/DOMAIN/** (JSON list)
  send-trajectory EP DOMAIN TOPIC        read a JointTrajectory as JSON on stdin and publish it as a ROS 2
                                          publisher would (rmw_zenoh's key expression and attachment)

EP is a Zenoh endpoint (tcp/127.0.0.1:PORT) this client connects to; multicast scouting is off. Exit 3 when a
package is missing (the Rust test skips outside CI and fails under CI), 4 on timeout.
"""
import json
import struct
import sys
import time

try:
    import numpy as np
    import zenoh
    from rosbags.typesys import Stores, get_typestore
except ImportError as e:  # pragma: no cover
    print(f"package missing: {e}", file=sys.stderr)
    sys.exit(3)

ts = get_typestore(Stores.ROS2_JAZZY)


def dds_name(ros_type):
    pkg, kind, name = ros_type.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def topic_key(domain, topic, ros_type):
    """<domain>/<fully qualified name without leading '/'>/<DDS type name>/<RIHS01 hash> (design.md)."""
    return f"{domain}/{topic.strip('/')}/{dds_name(ros_type)}/{ts.hash_rihs01(ros_type)}"


def open_session(endpoint):
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


def bits(x):
    """A float as its IEEE 754 bit pattern (an unsigned integer), so that JSON carries it exactly."""
    return struct.unpack("<Q", struct.pack("<d", x))[0]


def plain(value):
    if isinstance(value, np.ndarray):
        return [bits(float(x)) for x in value]
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if hasattr(value, "__dataclass_fields__"):
        return {k: plain(getattr(value, k)) for k in value.__dataclass_fields__ if k != "__msgtype__"}
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, (np.floating, float)):
        return bits(float(value))
    return value


def attachment(sample):
    """design.md: i64 LE sequence number, i64 LE timestamp (ns since the epoch), 1 byte GID length, GID."""
    if sample.attachment is None:
        return None
    raw = sample.attachment.to_bytes()
    seq, stamp = struct.unpack_from("<qq", raw, 0)
    gid_len = raw[16]
    return {"sequence": seq, "timestamp_ns": stamp, "gid_len": gid_len, "len": len(raw)}


def watch(endpoint, domain, topic, ros_type, count, timeout):
    session = open_session(endpoint)
    key = topic_key(domain, topic, ros_type)
    sub = session.declare_subscriber(key)
    deadline = time.monotonic() + timeout
    got = 0
    while got < count:
        if time.monotonic() > deadline:
            print(f"timeout: {got} of {count} on {key}", file=sys.stderr)
            return 4
        sample = sub.try_recv()
        if sample is None:
            time.sleep(0.001)
            continue
        msg = ts.deserialize_cdr(sample.payload.to_bytes(), ros_type)
        print(json.dumps({"key": str(sample.key_expr), "attachment": attachment(sample), "msg": plain(msg)}),
              flush=True)
        got += 1
    session.close()
    return 0


def tokens(endpoint, domain):
    session = open_session(endpoint)
    found = []
    for reply in session.liveliness().get(f"@ros2_lv/{domain}/**", timeout=5.0):
        if reply.ok is not None:
            found.append(str(reply.ok.key_expr))
    print(json.dumps(sorted(found)))
    session.close()
    return 0


def send_trajectory(endpoint, domain, topic):
    spec = json.load(sys.stdin)
    T = ts.types
    f64 = lambda xs: np.array(xs, dtype=np.float64)  # noqa: E731
    msg = T["trajectory_msgs/msg/JointTrajectory"](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id=""),
        joint_names=spec["joint_names"],
        points=[
            T["trajectory_msgs/msg/JointTrajectoryPoint"](
                positions=f64(p["positions"]),
                velocities=f64(p.get("velocities", [])),
                accelerations=f64(p.get("accelerations", [])),
                effort=f64([]),
                time_from_start=T["builtin_interfaces/msg/Duration"](sec=p["time"][0], nanosec=p["time"][1]),
            )
            for p in spec["points"]
        ],
    )
    payload = bytes(ts.serialize_cdr(msg, "trajectory_msgs/msg/JointTrajectory"))
    session = open_session(endpoint)
    pub = session.declare_publisher(topic_key(domain, topic, "trajectory_msgs/msg/JointTrajectory"))
    time.sleep(1.0)  # let the subscription's declaration reach this client
    att = struct.pack("<qqB", 1, time.time_ns(), 16) + bytes(16)
    pub.put(payload, attachment=att)
    time.sleep(0.5)
    session.close()
    return 0


def main(argv):
    cmd = argv[1] if len(argv) > 1 else ""
    if cmd == "joint-states":
        return watch(argv[2], int(argv[3]), "/joint_states", "sensor_msgs/msg/JointState", int(argv[4]), float(argv[5]))
    if cmd == "diagnostics":
        return watch(argv[2], int(argv[3]), "/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", int(argv[4]),
                     float(argv[5]))
    if cmd == "tokens":
        return tokens(argv[2], int(argv[3]))
    if cmd == "send-trajectory":
        return send_trajectory(argv[2], int(argv[3]), argv[4])
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv))
