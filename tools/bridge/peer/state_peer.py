#!/usr/bin/env python3
"""An independent reader of rtd-bridge's state stream: eclipse-zenoh (PyPI) and its own decoding of the
"rz" wire format (docs/topside.md, "Wire format"), written from the format's description, not from the
Rust code.

It subscribes to rtd/<instance>/state for --seconds, checks every message (magic, version, kind, length,
modes), counts gaps in bridge_seq and prints one JSON object: the counts and every (seq, joint 0's position,
mode) it decoded (the position as its f64 bit pattern), so that a test can compare them with what the daemon published on the vehicle.

Usage: state_peer.py --connect tcp/10.77.0.1:7447 --instance NAME --seconds 3
"""

import argparse
import json
import struct
import sys
import threading
import time

import zenoh

HEADER = struct.Struct("<2sBB")  # magic b"rz", wire version, kind
CYCLE = struct.Struct("<6QH")  # bridge_seq, seq, t_ns, lateness_ns, busy_ns, overruns, joint_count
JOINT = struct.Struct("<7dIIBBB")  # 7 f64, faults, warnings, mode, motion, homed
WIRE_VERSION = 1
KIND_STATE = 1
MODES = {0: "disabled", 1: "enabled", 2: "quick_stop", 3: "fault"}


def decode(payload: bytes):
    if len(payload) < HEADER.size + CYCLE.size:
        raise ValueError(f"short message: {len(payload)} bytes")
    magic, version, kind = HEADER.unpack_from(payload, 0)
    if magic != b"rz" or version != WIRE_VERSION or kind != KIND_STATE:
        raise ValueError(f"header {magic!r} v{version} kind {kind}")
    bridge_seq, seq, t_ns, _late, _busy, _overruns, n = CYCLE.unpack_from(payload, HEADER.size)
    expected = HEADER.size + CYCLE.size + n * JOINT.size
    if len(payload) != expected:
        raise ValueError(f"{len(payload)} bytes for {n} joints, expected {expected}")
    joints = []
    for i in range(n):
        f = JOINT.unpack_from(payload, HEADER.size + CYCLE.size + i * JOINT.size)
        if f[9] not in MODES:
            raise ValueError(f"joint {i}: mode byte {f[9]}")
        if f[11] > 1:
            raise ValueError(f"joint {i}: homed byte {f[11]}")
        joints.append({"position_rad": f[0], "mode": MODES[f[9]], "homed": bool(f[11])})
    return bridge_seq, seq, t_ns, joints


def f64_bits(x: float) -> int:
    return struct.unpack("<Q", struct.pack("<d", x))[0]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--connect", required=True)
    ap.add_argument("--instance", required=True)
    ap.add_argument("--seconds", type=float, default=3.0)
    args = ap.parse_args()

    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([args.connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)

    lock = threading.Lock()
    samples, errors = [], []

    def on_sample(sample):
        try:
            decoded = decode(bytes(sample.payload.to_bytes()))
        except ValueError as e:
            with lock:
                errors.append(str(e))
            return
        with lock:
            samples.append(decoded)

    sub = session.declare_subscriber(f"rtd/{args.instance}/state", on_sample)
    time.sleep(args.seconds)
    sub.undeclare()
    session.close()

    with lock:
        got = list(samples)
    gaps = sum(1 for a, b in zip(got, got[1:]) if b[0] != a[0] + 1)
    backwards = sum(1 for a, b in zip(got, got[1:]) if b[1] <= a[1])
    print(
        json.dumps(
            {
                "received": len(got),
                "malformed": len(errors),
                "errors": errors[:5],
                "bridge_seq_gaps": gaps,
                "seq_not_increasing": backwards,
                # Positions as their IEEE 754 bit patterns: exact whatever the reader's float parser does.
                "samples": [[s[1], f64_bits(s[3][0]["position_rad"]), s[3][0]["mode"]] for s in got if s[3]],
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
