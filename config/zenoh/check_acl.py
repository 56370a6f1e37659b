#!/usr/bin/env python3
"""Checks the shipped ACL (vehicle-bridge.json5 and topside-operator.json5) with eclipse-zenoh (PyPI), a Zenoh
independent of rtd's build: a stand-in for the bridge serves rtd/x/{command,info} and subscribes rtd/x/setpoint
with the vehicle's configuration; a peer on the plain TCP listener, without credentials, must get states and the
info but no answer to a command and no setpoint through; the operator on the mutual-TLS listener with the
CN=rtd-operator certificate must command and stream.

Usage: check_acl.py CERT_DIR TCP_PORT TLS_PORT   (certificates from make-certs.sh CERT_DIR 127.0.0.1)
Prints one JSON object with what each peer saw; exit 0 if all is as the ACL says, 1 if not.
"""

import json
import pathlib
import sys
import tempfile
import time

import zenoh

HERE = pathlib.Path(__file__).resolve().parent


def config(name, certs, tcp, tls):
    text = (HERE / name).read_text()
    text = text.replace("/etc/rtd/zenoh", str(certs))
    text = text.replace("tcp/0.0.0.0:7447", f"tcp/127.0.0.1:{tcp}").replace("tls/0.0.0.0:7448", f"tls/127.0.0.1:{tls}")
    path = pathlib.Path(tempfile.mkdtemp()) / name
    path.write_text(text)
    return zenoh.Config.from_file(str(path))


def peer(conf, endpoint):
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


def ask(session, key):
    t = time.monotonic()
    replies = []
    for r in session.get(key, payload=b"x", timeout=2.0):
        replies.append("ok" if r.ok else "err")
    return {"replies": replies, "after_s": round(time.monotonic() - t, 3)}


def main():
    certs, tcp, tls = pathlib.Path(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
    vehicle = zenoh.open(config("vehicle-bridge.json5", certs, tcp, tls))
    got = {"command": 0, "setpoint": 0}

    def on_command(q):
        got["command"] += 1
        q.reply(q.key_expr, b"accepted")

    keep = [
        vehicle.declare_queryable("rtd/x/command", on_command),
        vehicle.declare_queryable("rtd/x/info", lambda q: q.reply(q.key_expr, b"info")),
        vehicle.declare_subscriber("rtd/x/setpoint", lambda s: got.__setitem__("setpoint", got["setpoint"] + 1)),
    ]
    state = vehicle.declare_publisher("rtd/x/state")

    watcher = peer(zenoh.Config(), f"tcp/127.0.0.1:{tcp}")
    states = []
    keep.append(watcher.declare_subscriber("rtd/x/state", lambda s: states.append(1)))
    time.sleep(1.0)
    for _ in range(5):
        state.put(b"s")
        time.sleep(0.02)
    time.sleep(0.3)
    seen = {"watcher_states": len(states), "watcher_info": ask(watcher, "rtd/x/info"),
            "watcher_command": ask(watcher, "rtd/x/command")}
    watcher.put("rtd/x/setpoint", b"sp")
    time.sleep(0.3)
    seen["setpoints_from_watcher"] = got["setpoint"]

    operator = peer(config("topside-operator.json5", certs, tcp, tls), f"tls/127.0.0.1:{tls}")
    time.sleep(1.0)
    seen["operator_command"] = ask(operator, "rtd/x/command")
    operator.put("rtd/x/setpoint", b"sp")
    time.sleep(0.3)
    seen["setpoints_from_operator"] = got["setpoint"] - seen["setpoints_from_watcher"]
    seen["commands_served"] = got["command"]
    print(json.dumps(seen))
    ok = (
        seen["watcher_states"] == 5
        and seen["watcher_info"]["replies"] == ["ok"]
        and seen["watcher_command"]["replies"] == []
        and seen["setpoints_from_watcher"] == 0
        and seen["operator_command"]["replies"] == ["ok"]
        and seen["setpoints_from_operator"] == 1
        and seen["commands_served"] == 1
    )
    for s in (watcher, operator, vehicle):
        s.close()
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
