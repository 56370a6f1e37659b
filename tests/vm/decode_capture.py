#!/usr/bin/env python3
"""Decode a `candump -L` capture from the VM with the project's DBC (cantools) and check it.

Usage: decode_capture.py DBC CAPTURE [--watchdog-ms MS] [--expect-motion] [--final-zero-current N] [--show N]

cantools is an implementation of the DBC format independent of rtd-can, so a capture that decodes here
proves the frames on the real kernel CAN stack are the ones the spec (drivers/can/rtd_joint.dbc)
describes. Every frame must map to a DBC message, have the DBC's length and a valid CRC-8/SAE-J1850
(over the id, little-endian u16, and the payload before the CRC byte, as the DBC comment and
drivers/can/tests/cantools_check.py state). Rolling-counter gaps are reported, not failed: candump may
drop under emulation. Prints the first N decoded frames and a per-message summary.
With --watchdog-ms, every MotorCommand must carry that watchdog (the daemon's configured watchdog_ms).
With --expect-motion, some MotorCommand must enable the drive with a non-zero current (a move happened).
With --final-zero-current N, the last N MotorCommands must command zero current (a fault reaction).
Exit status: 0 all frames good and SYNC, MotorCommand, ResolverSample and MotorStatus all present;
1 otherwise; 2 on usage error or missing cantools.
"""
import argparse
import re
import sys

try:
    import cantools
except ImportError:
    print("decode_capture: python module 'cantools' is not installed (pip install cantools)", file=sys.stderr)
    sys.exit(2)

# candump -L: "(1700000000.123456) vcan0 123#DEADBEEF"
LINE = re.compile(r"^\((?P<ts>[0-9.]+)\) (?P<iface>\S+) (?P<id>[0-9A-Fa-f]{3})#(?P<data>[0-9A-Fa-f]*)$")
REQUIRED = ("SYNC", "MotorCommand", "ResolverSample", "MotorStatus")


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


def kind_of(msg_name):
    """'MotorCommand_1' -> 'MotorCommand'."""
    return msg_name.rsplit("_", 1)[0] if msg_name[-1].isdigit() else msg_name


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dbc")
    ap.add_argument("capture")
    ap.add_argument("--watchdog-ms", type=int, default=None)
    ap.add_argument("--expect-motion", action="store_true")
    ap.add_argument("--final-zero-current", type=int, default=0, metavar="N")
    ap.add_argument("--show", type=int, default=24, help="decoded frames to print (default 24)")
    args = ap.parse_args()

    db = cantools.database.load_file(args.dbc, strict=True)
    assert crc8_j1850(b"123456789") == 0x4B, "CRC-8/SAE-J1850 check value"
    errors = []
    per_id = {}  # frame id -> {"kind", "count", "last_counter", "gaps"}
    shown = 0
    total = 0
    commands = []  # (IqCommand A, Enable) of every MotorCommand, in capture order
    lines = []  # every decoded frame, printable
    first_moving = None  # index in `lines` of the first MotorCommand enabling the drive with current
    with open(args.capture) as f:
        for lineno, raw in enumerate(f, 1):
            line = raw.strip()
            if not line:
                continue
            m = LINE.match(line)
            if not m:
                errors.append(f"line {lineno}: not a standard-id candump -L frame: {line!r}")
                continue
            total += 1
            frame_id = int(m["id"], 16)
            data = bytes.fromhex(m["data"])
            try:
                msg = db.get_message_by_frame_id(dbc_id_for(frame_id))
            except KeyError:
                errors.append(f"line {lineno}: id {frame_id:03X} is in no DBC message")
                continue
            if len(data) != msg.length:
                errors.append(f"line {lineno}: {msg.name} length {len(data)} != DBC {msg.length}")
                continue
            crc = crc8_j1850(frame_id.to_bytes(2, "little") + data[:-1])
            if crc != data[-1]:
                errors.append(f"line {lineno}: {frame_id:03X}#{m['data']} CRC {data[-1]:#04x}, computed {crc:#04x}")
            values = msg.decode(data, decode_choices=False, scaling=True)
            kind = kind_of(msg.name)
            if kind == "MotorCommand":
                commands.append((values["IqCommand"], int(values["Enable"])))
                if first_moving is None and values["Enable"] and values["IqCommand"] != 0:
                    first_moving = len(lines)
            if kind == "MotorCommand" and args.watchdog_ms is not None:
                if int(values["WatchdogTimeout"]) != args.watchdog_ms:
                    errors.append(f"line {lineno}: MotorCommand watchdog {values['WatchdogTimeout']} ms, "
                                  f"configured {args.watchdog_ms} ms")
            st = per_id.setdefault(frame_id, {"kind": kind, "count": 0, "last": None, "gaps": 0})
            counter = int(values["Counter"])
            if st["last"] is not None and counter != (st["last"] + 1) % 256:
                st["gaps"] += 1
            st["last"] = counter
            st["count"] += 1
            pretty = " ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                              for k, v in msg.decode(data, decode_choices=True).items()
                              if not (k.startswith("Fault_") and v == 0))
            lines.append(f"  {frame_id:03X}#{m['data']:<16} {msg.name:<17} node {frame_id & 0x7F:>3}: {pretty}")
    for line in lines[:args.show]:
        print(line)
        shown += 1
    if first_moving is not None and first_moving >= args.show:
        print(f"  ... from frame {first_moving + 1}, the first command with current:")
        for line in lines[first_moving:first_moving + args.show // 2]:
            print(line)
            shown += 1
    if total > shown:
        print(f"  ... {total - shown} more frames")
    print(f"decode_capture: {total} frames, cantools {cantools.__version__}")
    for frame_id, st in sorted(per_id.items()):
        print(f"  {frame_id:03X} {st['kind']:<15} {st['count']:>5} frames, {st['gaps']} counter gaps")
    kinds = {st["kind"] for st in per_id.values()}
    for kind in REQUIRED:
        if kind not in kinds:
            errors.append(f"no {kind} frame in the capture")
    moving = sum(1 for iq, en in commands if en and iq != 0)
    print(f"  MotorCommand: {moving} of {len(commands)} enable the drive with non-zero current, "
          f"peak |i_q| {max((abs(iq) for iq, _ in commands), default=0):g} A")
    if args.expect_motion and moving == 0:
        errors.append("no MotorCommand enables the drive with a non-zero current (no move)")
    if args.final_zero_current:
        tail = commands[-args.final_zero_current:]
        print(f"  last {len(tail)} MotorCommands: i_q {[f'{iq:g}' for iq, _ in tail]} A, "
              f"enable {[en for _, en in tail]}")
        if len(tail) < args.final_zero_current or any(iq != 0 for iq, _ in tail):
            errors.append(f"the last {args.final_zero_current} MotorCommands do not all command zero current")
    for e in errors[:20]:
        print(f"  ERROR: {e}")
    if len(errors) > 20:
        print(f"  ... {len(errors) - 20} more errors")
    print(f"decode_capture: {'OK' if not errors else f'{len(errors)} errors'}")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
