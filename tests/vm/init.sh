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
# The homing state file's directory (vcan.toml): rtd refuses one that others may write, such as /tmp.
mkdir -p -m 0700 /var/lib/rtd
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
# Scenario 3: a move commanded over iceoryx2 (jog) completes through the real stack; then faults on it.

export RTD_INSTANCE=vmmove

# The first number after "KEY": in JSON file $2 (jog prints one joint; good enough for one).
json_num() {
    grep -o "\"$1\": *[-0-9.eE+]*" "$2" | head -n 1 | sed 's/.*: *//'
}

# The "faults" array of JSON file $1, e.g. ["resolver-feedback-lost"].
json_faults() {
    tr -d '\n ' <"$1" | grep -o '"faults":\[[^]]*\]' | head -n 1 | sed 's/"faults"://'
}

# True if |$1 - $2| <= $3.
near() {
    awk -v a="$1" -v b="$2" -v t="$3" 'BEGIN { d = a - b; if (d < 0) d = -d; exit !(a != "" && d <= t) }'
}

# True while the daemon runs; records why not otherwise.
rtd_alive() {
    kill -0 "$RTD_PID" 2>/dev/null
}

# jog with a generous reply timeout (TCG is slow); output in /tmp/jog.json.
jogj() {
    timeout 180 jog --timeout 20 --json "$@" >/tmp/jog.json 2>/tmp/jog.err
}

# Prints the daemon's CAN counters (tests/tests/vm.rs probe) into $1. grep -o: with --nocapture,
# libtest writes "test <name> ... " in front of the test's first line.
probe_counters() {
    RTD_VM_PROBE=can-counters timeout 120 rtd-vm-probe --exact guest_probe_prints_can_counters \
        --nocapture --test-threads=1 2>&1 | grep -o 'RTD-VM-STATS .*' >"$1"
}

# Field $2 of the RTD-VM-STATS line of file $1 that starts with $3 (bus=0 or joint=0).
counter() {
    grep "^RTD-VM-STATS $3 " "$1" | grep -o " $2=[0-9]*" | cut -d= -f2
}

scenario_move() {
    if ! start_sim; then
        result daemon-move fail "joint-sim exited: $(tail -n 1 /tmp/joint-sim.log)"
        return 1
    fi
    candump -L vcan0 >/tmp/move-capture.log 2>&1 &
    MOVE_DUMP=$!
    rtd --config /etc/rtd/vcan.toml >/tmp/rtd-move.log 2>&1 &
    RTD_PID=$!
    i=0
    until jogj status; do
        i=$((i + 1))
        if [ $i -gt 60 ] || ! rtd_alive; then
            show_tail rtd /tmp/rtd-move.log 30
            result daemon-move fail "daemon never answered jog status: $(cat /tmp/jog.err)"
            return 1
        fi
        sleep 1
    done
    start=$(json_num position_rad /tmp/jog.json)
    # Where the move starts in the capture: the host gets the capture from here on.
    MOVE_LINE=$(wc -l </tmp/move-capture.log)
    if ! jogj enable wrist; then
        result daemon-move fail "jog enable: $(cat /tmp/jog.err) $(cat /tmp/jog.json)"
        return 1
    fi
    # Relative: the joint is not homed. 0.5 rad at <= 1 rad/s, 5 rad/s^2.
    if ! jogj --joint wrist move 0.5 --rel --wait --timeout 120; then
        show_tail rtd /tmp/rtd-move.log 20
        result daemon-move fail "jog move: $(cat /tmp/jog.err) $(cat /tmp/jog.json)"
        return 1
    fi
    cp /tmp/jog.json /tmp/move.json
    sleep 1
    jogj status
    cp /tmp/jog.json /tmp/after-move.json
    end=$(json_num position_rad /tmp/after-move.json)
    target=$(awk -v a="$start" 'BEGIN { print a + 0.5 }')
    faults=$(json_faults /tmp/after-move.json)
    detail="position $start -> $end rad (target $target), faults $faults, mode $(grep -o '"mode": *"[a-z-]*"' /tmp/after-move.json | head -n 1)"
    if near "$end" "$target" 0.02 && [ "$faults" = "[]" ]; then
        result daemon-move pass "$detail"
    else
        cat /tmp/move.json
        result daemon-move fail "$detail"
    fi
}

scenario_sim_silent() {
    # The boards stop answering (SIGSTOP: the process is frozen, its socket stays open).
    kill -STOP "$SIM_PID"
    sleep 3
    jogj status
    faults=$(json_faults /tmp/jog.json)
    iq=$(json_num iq_command_a /tmp/jog.json)
    mode=$(grep -o '"mode": *"[a-z-]*"' /tmp/jog.json | head -n 1 | sed 's/.*: *//')
    sleep 1
    # The capture of the move and of the fault goes to the host, which checks that the daemon's last
    # MotorCommands carry zero current.
    stop "$MOVE_DUMP"
    echo "RTD-VM-CAPTURE-BEGIN name=daemon-move"
    # From just before the enable to the end (the fault reaction); a long one is cut in the middle.
    tail -n +$((MOVE_LINE > 10 ? MOVE_LINE - 10 : 1)) /tmp/move-capture.log >/tmp/move-excerpt.log
    if [ "$(wc -l </tmp/move-excerpt.log)" -le 1500 ]; then
        cat /tmp/move-excerpt.log
    else
        head -n 1000 /tmp/move-excerpt.log
        tail -n 400 /tmp/move-excerpt.log
    fi
    echo "RTD-VM-CAPTURE-END name=daemon-move"
    detail="sim frozen: mode $mode, faults $faults, iq_command $iq A"
    case "$faults" in
    *feedback-lost* | *status-lost*)
        if [ "$mode" = '"fault"' ] && near "$iq" 0 0; then
            result sim-silent pass "$detail"
        else
            result sim-silent fail "$detail"
        fi
        ;;
    *) result sim-silent fail "$detail" ;;
    esac
    kill -CONT "$SIM_PID"
}

scenario_link_down_up() {
    ip link set vcan0 down
    sleep 3
    alive_down=no
    rtd_alive && alive_down=yes
    ip link set vcan0 up
    sleep 2
    # joint-sim waits for a link that went down (like powered boards); if it exited anyway, the
    # detail says so and it is started again, so the daemon's own recovery is still tested.
    sim_note="joint-sim survived"
    if ! kill -0 "$SIM_PID" 2>/dev/null; then
        wait "$SIM_PID" 2>/dev/null
        sim_note="joint-sim exited ($(tail -n 1 /tmp/joint-sim.log)), restarted"
        start_sim
    fi
    sleep 2
    jogj clear wrist
    cleared=$?
    jogj enable wrist
    enabled=$?
    jogj --joint wrist move 0.2 --rel --wait --timeout 120
    moved=$?
    err=$(cat /tmp/jog.err)
    detail="daemon alive while down: $alive_down; $sim_note; after up: clear $cleared, enable $enabled, move $moved $err"
    if [ "$alive_down" = yes ] && rtd_alive && [ "$cleared" = 0 ] && [ "$enabled" = 0 ] && [ "$moved" = 0 ]; then
        result link-down-up pass "$detail"
    else
        show_tail rtd /tmp/rtd-move.log 20
        result link-down-up fail "$detail"
    fi
}

scenario_bad_frames() {
    probe_counters /tmp/counters-before.log
    # Per round: a resolver sample and a motor status with a wrong CRC, a resolver sample one byte
    # long, SYNC with a wrong length, two ids no joint has, an extended-id frame. 7 frames a round.
    n=0
    for r in 1 2 3 4 5; do
        cansend vcan0 101#0000000000000000
        cansend vcan0 182#FFFFFFFFFFFFFFFF
        cansend vcan0 101#00
        cansend vcan0 080#00112233
        cansend vcan0 555#DEADBEEF
        cansend vcan0 7FF#
        cansend vcan0 1FFFFFFF#0102
        n=$((n + 7))
        sleep 0.2
    done
    sleep 2
    probe_counters /tmp/counters-after.log
    cat /tmp/counters-before.log /tmp/counters-after.log
    deltas=
    for f in "bus=0 rx_unclaimed" "joint=0 crc_errors" "joint=0 counter_errors" "joint=0 missed"; do
        set -- $f
        b=$(counter /tmp/counters-before.log "$2" "$1")
        a=$(counter /tmp/counters-after.log "$2" "$1")
        if [ -n "$a" ]; then
            deltas="$deltas $1.$2+$((a - ${b:-0}))"
        else
            deltas="$deltas $1.$2=n/a"
        fi
    done
    ca=$(counter /tmp/counters-after.log crc_errors joint=0)
    cb=$(counter /tmp/counters-before.log crc_errors joint=0)
    crc=$((${ca:-0} - ${cb:-0}))
    ua=$(counter /tmp/counters-after.log rx_unclaimed bus=0)
    ub=$(counter /tmp/counters-before.log rx_unclaimed bus=0)
    unclaimed=$((${ua:-0} - ${ub:-0}))
    detail="$n bad frames sent; counter changes:$deltas"
    if ! rtd_alive; then
        show_tail rtd /tmp/rtd-move.log 20
        result bad-frames fail "daemon died: $detail"
    elif [ ! -s /tmp/counters-after.log ]; then
        result bad-frames fail "no counters from the probe"
    elif grep -q panicked /tmp/rtd-move.log; then
        result bad-frames fail "daemon panicked: $detail"
    elif [ "$crc" -ge 10 ] && [ "$unclaimed" -ge 20 ]; then
        # The 10 frames with a joint's id and a wrong CRC (2 a round, 5 rounds) count as the joint's
        # CRC errors; the 20 standard-id frames no codec accepts (short, wrong length, foreign ids: 4 a
        # round) as the bus's unclaimed frames. Extended ids are not CAN frames of this protocol and
        # are not required to be counted.
        result bad-frames pass "$detail"
    else
        result bad-frames fail "$detail"
    fi
}

scenario_foreign_master_start() {
    # A second daemon on the bus the first one drives: it must hear the first one's SYNC while it listens,
    # refuse to start (exit 2) and say who is there, without sending a frame that disturbs the first.
    probe_counters /tmp/counters-fm-before.log
    RTD_INSTANCE=vmother timeout 120 rtd --config /etc/rtd/vcan.toml --state-file /var/lib/rtd/other.state.toml \
        >/tmp/rtd-other.log 2>&1
    rc=$?
    probe_counters /tmp/counters-fm-after.log
    said=no
    grep -q "another master is driving it: a SYNC (CAN id 0x080)" /tmp/rtd-other.log && said=yes
    before=$(counter /tmp/counters-fm-before.log missed joint=0)
    after=$(counter /tmp/counters-fm-after.log missed joint=0)
    detail="second rtd exit $rc, named the SYNC: $said, first daemon alive: $(rtd_alive && echo yes || echo no), its missed frames ${before:-?} -> ${after:-?}"
    if [ "$rc" = 2 ] && [ "$said" = yes ] && rtd_alive; then
        result foreign-master-start pass "$detail"
    else
        show_tail other /tmp/rtd-other.log 10
        result foreign-master-start fail "$detail"
    fi
}

scenario_foreign_master_running() {
    # Another master's SYNC while the daemon runs (a frame the daemon itself sent, replayed by cansend: a valid
    # CRC): every joint of the bus latches foreign-master with zero current, and a clear works only after the
    # other master has been quiet for the hold time (250 ms).
    sync=$(grep -o ' vcan0 080#[0-9A-Fa-f]*' /tmp/move-capture.log | tail -n 1 | sed 's/ vcan0 //')
    if [ -z "$sync" ]; then
        result foreign-master-running fail "no SYNC frame in the move capture to replay"
        return
    fi
    for i in 1 2 3 4 5 6 7 8 9 10; do
        cansend vcan0 "$sync"
        sleep 0.05
    done
    jogj status
    faults=$(json_faults /tmp/jog.json)
    iq=$(json_num iq_command_a /tmp/jog.json)
    latched=no
    echo "$faults" | grep -q foreign-master && latched=yes
    sleep 1
    jogj clear wrist
    cleared=$?
    jogj status
    after=$(json_faults /tmp/jog.json)
    detail="replayed $sync x10: faults $faults, iq command ${iq:-?} A; clear after 1 s quiet: exit $cleared, faults then $after"
    if [ "$latched" = yes ] && near "${iq:-x}" 0 0 && [ "$cleared" = 0 ] && ! echo "$after" | grep -q foreign-master; then
        result foreign-master-running pass "$detail"
    else
        show_tail rtd /tmp/rtd-move.log 10
        result foreign-master-running fail "$detail"
    fi
}

scenario_clean_stop() {
    kill -TERM "$RTD_PID"
    wait "$RTD_PID"
    rc=$?
    stop "$SIM_PID"
    if [ "$rc" = 0 ] && ! grep -q panicked /tmp/rtd-move.log; then
        result clean-stop pass "rtd exit 0 on SIGTERM, no panic in its log"
    else
        show_tail rtd /tmp/rtd-move.log 20
        result clean-stop fail "rtd exit $rc"
    fi
}

# ---------------------------------------------------------------------------------------------------

echo "RTD-VM-BOOTED kernel=$(uname -r)"
if scenario_vcan_up; then
    scenario_conformance
    scenario_candump_cansend
    scenario_capture
    if scenario_move; then
        scenario_sim_silent
        scenario_link_down_up
        scenario_bad_frames
        scenario_foreign_master_start
        scenario_foreign_master_running
        scenario_clean_stop
    fi
fi
echo "RTD-VM-DONE failed=$FAILED"
sync
poweroff -f
