#!/bin/sh
# /init of the SocketCAN test VM (assembled by tests/vm/run.sh; runs as PID 1 under busybox sh).
#
# Brings up vcan0 on the guest's real kernel CAN stack, runs the scenarios in order and reports each on
# the serial console as one machine-readable line:
#   RTD-VM-RESULT name=<scenario> status=pass|fail detail=<one line, no newlines>
# Bus captures for the host to decode go between
#   RTD-VM-CAPTURE-BEGIN name=<capture>   ...candump -L lines...   RTD-VM-CAPTURE-END name=<capture>
# and the last line is `RTD-VM-DONE`, then the guest powers off. The host (run.sh) treats a missing
# RTD-VM-DONE as a hung or crashed guest. Nothing here measures time: TCG timing is not a figure.
#
# Not `set -e`: a failing scenario is reported and the next one still runs.

export PATH=/opt/rtd/bin:/bin:/sbin:/usr/bin:/usr/sbin
/bin/busybox --install -s /bin
mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev
mkdir -p /dev/shm /tmp
# iceoryx2 keeps its shared memory in /dev/shm and its service files under /tmp.
mount -t tmpfs -o mode=1777 tmpfs /dev/shm
mount -t tmpfs -o mode=1777 tmpfs /tmp
ip link set lo up

# The guest reports and powers off even if a scenario wedges: the host's `timeout` is the last resort.
FAILED=0

result() {
    # $1 name, $2 pass|fail, $3... detail
    name=$1
    status=$2
    shift 2
    detail=$(echo "$*" | tr '\n' ' ' | cut -c1-300)
    echo "RTD-VM-RESULT name=$name status=$status detail=$detail"
    [ "$status" = pass ] || FAILED=1
}

# Prints a file's last lines with a prefix, so that a failure shows its cause in the host log.
show_tail() {
    # $1 prefix, $2 file, $3 lines
    [ -f "$2" ] && tail -n "${3:-15}" "$2" | sed "s/^/$1: /"
}

# Kills a background process started by a scenario and reaps it.
stop() {
    for pid in "$@"; do
        kill "$pid" 2>/dev/null
    done
    for pid in "$@"; do
        wait "$pid" 2>/dev/null
    done
}

# Counts the lines of candump -L capture $1 whose frame id is $2 (three hex digits).
count_id() {
    grep -c " vcan0 $2#" "$1"
}

# ---------------------------------------------------------------------------------------------------
# Scenario 1: the kernel's CAN stack, vcan0, rtd-can's conformance suite, can-utils as a peer.

scenario_vcan_up() {
    MODDIR=/lib/modules/can
    for m in can can-raw can-dev vcan; do
        if ! out=$(insmod "$MODDIR/$m.ko" 2>&1); then
            result vcan-up fail "insmod $m.ko: $out"
            return 1
        fi
    done
    if ! out=$(ip link add dev vcan0 type vcan 2>&1 && ip link set vcan0 up 2>&1); then
        result vcan-up fail "ip link: $out"
        return 1
    fi
    if ip link show vcan0 | grep -q "UP"; then
        result vcan-up pass "can, can-raw, can-dev, vcan loaded; vcan0 is up"
    else
        result vcan-up fail "vcan0 not up: $(ip link show vcan0 2>&1)"
        return 1
    fi
}

scenario_conformance() {
    # The test binary is rtd-can's tests/vcan.rs (feature conformance): two SocketCanBus on vcan0.
    RTD_TEST_VCAN=1 RTD_VCAN_IFACE=vcan0 timeout 300 /opt/rtd/bin/rtd-can-vcan-conformance \
        --test-threads=1 >/tmp/conformance.log 2>&1
    rc=$?
    summary=$(grep "^test result:" /tmp/conformance.log | head -n 1)
    if [ "$rc" = 0 ] && grep -q "1 passed" /tmp/conformance.log; then
        result conformance pass "rtd-can conformance on vcan0: $summary"
    else
        show_tail conformance /tmp/conformance.log 30
        result conformance fail "exit $rc: $summary"
    fi
}

scenario_candump_cansend() {
    # candump (can-utils) and cansend are independent of rtd: they prove the stack itself moves frames,
    # standard and extended ids, empty and full payloads.
    timeout 60 candump -L -n 4 vcan0 >/tmp/exchange.log 2>&1 &
    dump=$!
    sleep 1
    cansend vcan0 123#DEADBEEF
    cansend vcan0 7FF#
    cansend vcan0 001#0102030405060708
    cansend vcan0 12345678#CAFE
    wait "$dump"
    rc=$?
    got=$(sed 's/^([0-9.]*) //' /tmp/exchange.log | tr '\n' ' ')
    want="vcan0 123#DEADBEEF vcan0 7FF# vcan0 001#0102030405060708 vcan0 12345678#CAFE "
    if [ "$rc" = 0 ] && [ "$got" = "$want" ]; then
        result candump-cansend pass "4 frames sent by cansend, received by candump in order"
    else
        result candump-cansend fail "candump exit $rc, got: $got"
    fi
}

# ---------------------------------------------------------------------------------------------------
# Scenario 2: joint-sim plays the boards, rtd drives them, candump captures the bus for the host to
# decode with the DBC.

SIM_PID=
RTD_PID=

start_sim() {
    joint-sim --iface vcan0 --joints 1 --seed 7 >/tmp/joint-sim.log 2>&1 &
    SIM_PID=$!
    sleep 1
    if ! kill -0 "$SIM_PID" 2>/dev/null; then
        show_tail joint-sim /tmp/joint-sim.log
        return 1
    fi
}

scenario_capture() {
    if ! start_sim; then
        result sim-capture fail "joint-sim exited: $(tail -n 1 /tmp/joint-sim.log)"
        return 1
    fi
    candump -L vcan0 >/tmp/capture.log 2>&1 &
    dump=$!
    sleep 1
    # The daemon runs a fixed time and stops cleanly (disabling the joint); --duration is its own.
    timeout 120 rtd --config /etc/rtd/vcan.toml --instance vmcap --duration 4 >/tmp/rtd-capture.log 2>&1
    rc=$?
    sleep 1
    stop "$dump"
    stop "$SIM_PID"
    frames=$(wc -l </tmp/capture.log)
    sync=$(count_id /tmp/capture.log 080)
    cmd=$(count_id /tmp/capture.log 202)
    res=$(count_id /tmp/capture.log 101)
    sta=$(count_id /tmp/capture.log 182)
    echo "RTD-VM-CAPTURE-BEGIN name=daemon-and-sim"
    # A bounded excerpt: the host decodes every line of it.
    head -n 400 /tmp/capture.log
    echo "RTD-VM-CAPTURE-END name=daemon-and-sim"
    detail="rtd exit $rc; $frames frames: SYNC $sync, MotorCommand $cmd, ResolverSample $res, MotorStatus $sta"
    if [ "$rc" = 0 ] && [ "$sync" -gt 10 ] && [ "$cmd" -gt 10 ] && [ "$res" -gt 10 ] && [ "$sta" -gt 10 ]; then
        result sim-capture pass "$detail"
    else
        show_tail rtd /tmp/rtd-capture.log 30
        show_tail joint-sim /tmp/joint-sim.log
        result sim-capture fail "$detail"
    fi
}

# ---------------------------------------------------------------------------------------------------

echo "RTD-VM-BOOTED kernel=$(uname -r)"
if scenario_vcan_up; then
    scenario_conformance
    scenario_candump_cansend
    scenario_capture
fi
echo "RTD-VM-DONE failed=$FAILED"
sync
poweroff -f
