#!/usr/bin/env python3
"""An independent CiA 402 drive for rtd's tests: python-canopen (not rtd's code) plays the drive.

python-canopen's LocalNode serves the object dictionary of an EDS file (SDO server), produces the
heartbeat, and packs/unpacks the PDOs as their mapping says; this script adds what a drive does on
top: the boot-up after an NMT reset, the CiA 402 power state machine driven by the controlword, a
first-order torque-to-motion model (J dw/dt = T - b w, on the motor shaft), synchronous TPDOs sent
on SYNC, RPDOs applied at the next SYNC, EMCY on a fault, and the watch on its master that rtd's boot sets up:
the consumer heartbeat time 0x1016:01 (master node, ms) and the abort connection option 0x6007 (1: fault) --
a drive in operation enabled whose master's heartbeat stops goes to fault with EMCY 0x8130.

It reaches rtd over python-can's `cannelloni` interface (the can-cannelloni package: cannelloni's TCP
mode), connecting to HOST:PORT. Commands on stdin, one per line: `fault 0x2310` (go to fault with this
EMCY error code), `quit`. Events on stdout, one JSON object per line.

Usage: python_drive.py HOST:PORT NODE EDS
"""
import json
import struct
import sys
import threading
import time

import canopen

INERTIA = 9.6e-6       # kg m^2, the paper's rotor (rtd-model's J)
DAMPING = 2e-5         # N m s/rad, the paper's k_b
RATED_NM = 0.132       # 0x6076's default, 132 mN m
INC_PER_REV = 65536    # 0x608F:01

# CiA 402 statusword bits 0-3, 5, 6 of each state, and the voltage-enabled bit 4.
STATES = {
    "switch on disabled": 0x40, "ready to switch on": 0x21, "switched on": 0x23,
    "operation enabled": 0x27, "quick stop active": 0x07, "fault": 0x08,
}


def say(**event):
    print(json.dumps(event), flush=True)


def command_of(cw, previous):
    """The CiA 402 command a controlword carries (Table 25 of the profile)."""
    if cw & 0x80 and not previous & 0x80:
        return "fault reset"
    if not cw & 0x02:
        return "disable voltage"
    if not cw & 0x04:
        return "quick stop"
    if not cw & 0x01:
        return "shutdown"
    if not cw & 0x08:
        return "switch on"
    return "enable operation"


def next_state(state, command):
    if state == "fault":
        return "switch on disabled" if command == "fault reset" else state
    if command == "disable voltage":
        return "switch on disabled"
    if command == "quick stop":
        return "quick stop active" if state == "operation enabled" else "switch on disabled"
    if command == "shutdown":
        return "ready to switch on" if state in ("switch on disabled", "switched on", "operation enabled") else state
    if command == "switch on":
        return {"ready to switch on": "switched on", "operation enabled": "switched on"}.get(state, state)
    if command == "enable operation":
        return {"ready to switch on": "switched on", "switched on": "operation enabled"}.get(state, state)
    return state


class Drive:
    def __init__(self, network, node):
        self.network = network
        self.node = node
        self.lock = threading.Lock()
        self.state = "switch on disabled"
        self.previous_cw = 0
        self.pending = {}        # RPDO values received since the last SYNC
        self.values = {}         # (index, sub) -> value applied
        self.angle = 0.0         # motor shaft, rad
        self.speed = 0.0         # rad/s
        self.torque = 0.0        # N m applied
        self.configured = False
        self.master = None       # (node, timeout s) from 0x1016:01, once operational
        self.master_seen = None  # monotonic time of the master's last heartbeat (None: not armed)

    def od(self, index, sub=0):
        return self.node.sdo[index].raw if sub == 0 else self.node.sdo[index][sub].raw

    def statusword(self):
        sw = STATES[self.state] | 0x200  # remote
        if self.state in ("ready to switch on", "switched on", "operation enabled", "quick stop active"):
            sw |= 0x10
        return sw

    def on_nmt(self, can_id, data, timestamp):
        cmd, target = struct.unpack_from("BB", data)
        if target not in (0, self.node.id):
            return
        if cmd in (0x81, 0x82):
            # python-canopen's NMT slave changes state but sends no boot-up on a received reset:
            # send it, then enter pre-operational (which starts the heartbeat at 0x1017's time).
            self.configured = False
            self.node.nmt.send_command(0x82)
            self.node.nmt.send_command(0x80)
            say(event="boot-up")
        elif cmd == 0x01:
            self.node.tpdo.read(from_od=False)
            self.node.rpdo.read(from_od=False)
            for m in self.node.rpdo.map.values():
                if m.enabled:
                    m.add_callback(self.on_rpdo)
            self.configured = True
            entry = self.od(0x1016, 1)
            if entry & 0xFFFF and (entry >> 16) & 0x7F:
                self.master = ((entry >> 16) & 0x7F, (entry & 0xFFFF) / 1000)
                self.network.subscribe(0x700 + self.master[0], self.on_master_heartbeat)
            say(event="operational", master=self.master, abort_connection=self.od(0x6007), mode=self.od(0x6060), sync_period_us=self.od(0x1006),
                heartbeat_ms=self.od(0x1017),
                tpdo1=[hex(v.index) for v in self.node.tpdo[1].map],
                rpdo1=[hex(v.index) for v in self.node.rpdo[1].map])

    def on_master_heartbeat(self, can_id, data, timestamp):
        self.master_seen = time.monotonic()

    def watch_master(self):
        """CiA 301's heartbeat consumer, armed by the first heartbeat; CiA 402's 0x6007 on its loss."""
        while True:
            time.sleep(0.01)
            seen, master = self.master_seen, self.master
            if seen is None or master is None or time.monotonic() - seen <= master[1]:
                continue
            self.master_seen = None
            if self.state in ("operation enabled", "quick stop active") and self.od(0x6007) == 1:
                self.fault(0x8130)

    def on_rpdo(self, pdo_map):
        with self.lock:
            for var in pdo_map.map:
                self.pending[(var.index, var.subindex)] = var.raw

    def on_sync(self, can_id, data, timestamp):
        if not self.configured or self.node.nmt.state != "OPERATIONAL":
            return
        with self.lock:
            self.sample_and_send()
            self.values.update(self.pending)
            self.pending.clear()
            self.apply()
            self.integrate()

    def sample_and_send(self):
        per_rad = INC_PER_REV / (2 * 3.141592653589793)
        current = {
            0x6041: self.statusword(),
            0x6064: int(round(self.angle * per_rad)),
            0x606C: int(round(self.speed * per_rad)),
            0x6077: int(round(self.torque / RATED_NM * 1000)),
            0x6061: self.od(0x6060),
        }
        for m in self.node.tpdo.map.values():
            if m.enabled and m.trans_type is not None and 1 <= m.trans_type <= 240:
                for var in m.map:
                    var.raw = current[var.index]
                m.transmit()

    def apply(self):
        cw = self.values.get((0x6040, 0), 0)
        before = self.state
        self.state = next_state(self.state, command_of(cw, self.previous_cw))
        self.previous_cw = cw
        if before != self.state:
            say(event="state", state=self.state)
            if before == "fault":
                self.node.emcy.send(0x0000, 0)
        if self.state == "operation enabled" and self.od(0x6060) == 10:
            self.torque = self.values.get((0x6071, 0), 0) * RATED_NM / 1000
        else:
            self.torque = 0.0

    def integrate(self):
        dt = (self.od(0x1006) or 1000) / 1e6
        self.speed += dt * (self.torque - DAMPING * self.speed) / INERTIA
        self.angle += dt * self.speed

    def fault(self, code):
        with self.lock:
            self.state = "fault"
            self.torque = 0.0
        say(event="state", state="fault", error_code=code)
        try:
            self.node.emcy.send(code, 0x01 | (0x02 if code >> 12 == 2 else 0x80))
        except Exception as e:  # the master's link may be gone (0x8130): the fault stands without the EMCY
            say(event="emcy not sent", error=str(e))


def main():
    channel, node_id, eds = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    network = canopen.Network()
    node = canopen.LocalNode(node_id, eds)
    network.add_node(node)
    drive = Drive(network, node)
    network.subscribe(0x000, drive.on_nmt)
    network.subscribe(0x080, drive.on_sync)
    threading.Thread(target=drive.watch_master, daemon=True).start()
    # Connect only once the dictionary is loaded and the NMT handler listens: a master that resets the node
    # as soon as it connects (rtd) must not reach a drive still reading its EDS.
    network.connect(interface="cannelloni", channel=channel)
    node.nmt.send_command(0x82)   # power-up: boot-up message
    node.nmt.send_command(0x80)
    say(event="ready")
    for line in sys.stdin:
        words = line.split()
        if words[:1] == ["fault"]:
            drive.fault(int(words[1], 0))
        elif words[:1] == ["quit"]:
            break
    network.disconnect()


if __name__ == "__main__":
    main()
