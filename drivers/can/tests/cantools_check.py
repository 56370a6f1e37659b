#!/usr/bin/env python3
"""Decode the golden frames with cantools and the DBC, print them, and check every signal.

Usage: python3 cantools_check.py [DBC] [GOLDEN]   (defaults: ../rtd_joint.dbc, golden_frames.txt)

Independent of the Rust code: cantools reads the DBC, the expected values come from
golden_frames.txt, and the CRC-8/SAE-J1850 is recomputed here. Exit status 0 if all agree,
1 on any mismatch, 2 if cantools is missing.
"""
import math
import os
import sys

try:
    import cantools
except ImportError:
    print("cantools_check: python module 'cantools' is not installed (pip install cantools)", file=sys.stderr)
    sys.exit(2)

HERE = os.path.dirname(os.path.abspath(__file__))


def crc8_j1850(data):
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def dbc_id_for(frame_id):
    """The DBC lists node 1; other nodes shift the id within the function base (see the DBC comment)."""
    return frame_id if frame_id == 0x080 else (frame_id & ~0x7F) | 1


def main():
    dbc_path = sys.argv[1] if len(sys.argv) > 1 else os.path.join(HERE, "..", "rtd_joint.dbc")
    golden_path = sys.argv[2] if len(sys.argv) > 2 else os.path.join(HERE, "golden_frames.txt")
    db = cantools.database.load_file(dbc_path, strict=True)
    assert crc8_j1850(b"123456789") == 0x4B
    failures = 0
    count = 0
    with open(golden_path) as f:
        for line in f:
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            words = line.split()
            frame_id_hex, data_hex = words[0].split("#")
            frame_id = int(frame_id_hex, 16)
            data = bytes.fromhex(data_hex)
            expected = {k: float(v) for k, v in (w.split("=") for w in words[1:])}
            msg = db.get_message_by_frame_id(dbc_id_for(frame_id))
            decoded = msg.decode(data, decode_choices=False, scaling=True)
            shown = msg.decode(data, decode_choices=True)
            print(f"{frame_id:03X}#{data_hex} {msg.name} (node {frame_id & 0x7F}): {shown}")
            count += 1
            if len(data) != msg.length:
                print(f"  MISMATCH: length {len(data)} != DBC {msg.length}")
                failures += 1
            if set(decoded) != set(expected):
                print(f"  MISMATCH: signals {sorted(decoded)} != expected {sorted(expected)}")
                failures += 1
            for name, want in expected.items():
                got = decoded.get(name)
                tol = msg.get_signal_by_name(name).scale * 5e-3
                if got is None or not math.isclose(got, want, rel_tol=0, abs_tol=tol):
                    print(f"  MISMATCH: {name} = {got}, expected {want}")
                    failures += 1
            crc = crc8_j1850(frame_id.to_bytes(2, "little") + data[:-1])
            if crc != data[-1]:
                print(f"  MISMATCH: CRC byte {data[-1]:#04x}, computed {crc:#04x}")
                failures += 1
            # Round trip through cantools' encoder (CRC is a plain signal there, so it round-trips too).
            if msg.encode(decoded, scaling=True) != data:
                print(f"  MISMATCH: cantools re-encode gives {msg.encode(decoded).hex()}")
                failures += 1
    if count == 0:
        print("cantools_check: no golden frames found", file=sys.stderr)
        return 1
    print(f"cantools_check: {count} frames, {failures} mismatches (cantools {cantools.__version__})")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
