#!/usr/bin/env bash
# SocketCAN end to end on a real kernel CAN stack, in a VM.
#
# The development and CI machines' kernel has no SocketCAN (no vcan, socket(AF_CAN) fails), so this
# boots a stock Debian kernel (resolved at run time) under qemu with an initramfs holding busybox, the
# CAN modules, can-utils and the project's binaries, and runs the scenarios of tests/vm/init.sh on
# vcan0. Results come back on the serial console as `RTD-VM-RESULT name=... status=pass|fail ...`;
# bus captures come back between RTD-VM-CAPTURE markers and are decoded here with the project's DBC
# (cantools, tests/vm/decode_capture.py). Exit status: 0 all passed, 1 a scenario failed or the guest
# hung/crashed, 2 the harness could not be set up (packages, kernel, build).
#
# Usage: bash tests/vm/run.sh            (root for apt-get when packages are missing)
# Environment:
#   RTD_VM_DIR      work dir: kernel cache, initramfs, logs (default $CARGO_TARGET_DIR/vm or target/vm)
#   RTD_VM_TIMEOUT  host-side limit of one boot, s (default 600; a hung guest is killed)
#   RTD_VM_ACCEL    qemu accelerator (default tcg; kvm under nested virtualization was seen to hang)
# The initramfs staging dir ($RTD_VM_DIR/root) and console.log stay after a run for inspection.
# Nothing here is a timing figure: under TCG the guest runs many times slower than the host.
set -euo pipefail

HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
REPO=$(cd "$HERE/../.." && pwd)
TARGET=${CARGO_TARGET_DIR:-$REPO/target}
WORK=${RTD_VM_DIR:-$TARGET/vm}
TIMEOUT=${RTD_VM_TIMEOUT:-600}
ACCEL=${RTD_VM_ACCEL:-tcg}
# The scenarios the guest must report, in order; a missing one is a failure.
EXPECTED=(vcan-up conformance candump-cansend sim-capture daemon-move sim-silent link-down-up bad-frames
    foreign-master-start foreign-master-running clean-stop)
# The bus captures the guest must send back (tests/vm/init.sh); a missing or undecodable one is a failure.
EXPECTED_CAPTURES=(daemon-and-sim daemon-move)

log() { printf 'vm: %s\n' "$*" >&2; }
die() {
    log "error: $*"
    exit 2
}

# --- 1. packages ------------------------------------------------------------------------------------
ensure_packages() {
    local missing=()
    command -v qemu-system-x86_64 >/dev/null || missing+=(qemu-system-x86)
    [ -x /bin/busybox ] && file_is_static /bin/busybox || missing+=(busybox-static)
    command -v cpio >/dev/null || missing+=(cpio)
    command -v candump >/dev/null && command -v cansend >/dev/null || missing+=(can-utils)
    command -v dpkg-deb >/dev/null || die "dpkg-deb not found: this harness needs a Debian-like host"
    if [ ${#missing[@]} -gt 0 ]; then
        log "installing ${missing[*]}"
        [ "$(id -u)" = 0 ] || die "need root to apt-get install ${missing[*]}"
        export DEBIAN_FRONTEND=noninteractive
        apt-get update -qq
        apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
    fi
}

# True if the ELF file needs no dynamic loader.
file_is_static() {
    ! ldd "$1" >/dev/null 2>&1
}

# --- 2. kernel --------------------------------------------------------------------------------------
# Sets KERNEL (vmlinuz path) and MODULES (lib/modules/<version> dir).
fetch_kernel() {
    local pkg deb dir
    # linux-image-amd64 is a meta package; its dependency names the versioned image and changes with
    # Debian point releases, so it is resolved here, never written down.
    resolve() { apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-[0-9]/ { print $2; exit }'; }
    pkg=$(resolve)
    # A fresh container may have no package lists yet.
    if [ -z "$pkg" ] && [ "$(id -u)" = 0 ]; then
        apt-get update -qq
        pkg=$(resolve)
    fi
    [ -n "$pkg" ] || die "apt-cache depends linux-image-amd64 names no linux-image-<version> package (apt-get update?)"
    mkdir -p "$WORK/cache"
    deb=$(find "$WORK/cache" -maxdepth 1 -name "${pkg}_*.deb" | sort | tail -n 1)
    if [ -z "$deb" ]; then
        log "downloading $pkg"
        (cd "$WORK/cache" && apt-get download -q "$pkg" 2>&1 | grep -v '^W: Download is performed unsandboxed' >&2) || true
        deb=$(find "$WORK/cache" -maxdepth 1 -name "${pkg}_*.deb" | sort | tail -n 1)
        [ -n "$deb" ] || die "apt-get download $pkg failed"
    fi
    dir="$WORK/cache/$(basename "$deb" .deb)"
    if [ ! -d "$dir/boot" ]; then
        log "unpacking $(basename "$deb")"
        rm -rf "$dir.tmp"
        dpkg-deb -x "$deb" "$dir.tmp"
        mv "$dir.tmp" "$dir"
    fi
    KERNEL=$(find "$dir/boot" -name 'vmlinuz-*' | head -n 1)
    MODULES=$(find "$dir/lib/modules" -mindepth 1 -maxdepth 1 -type d | head -n 1)
    [ -f "$KERNEL" ] && [ -d "$MODULES" ] || die "no vmlinuz or lib/modules in $deb"
    log "kernel $(basename "$KERNEL") from $(basename "$deb")"
}

# --- 3. binaries ------------------------------------------------------------------------------------
# Prints the path of integration test $2 of package $1 (further args go to cargo), building it.
test_executable() {
    local pkg=$1 test=$2
    shift 2
    # The executable's name has a hash in it: ask cargo for it.
    (cd "$REPO" && cargo test --locked -p "$pkg" "$@" --test "$test" --no-run --message-format=json) |
        TEST="$test" python3 -c '
import json, os, sys
for line in sys.stdin:
    try:
        m = json.loads(line)
    except ValueError:
        continue
    # Compiler errors arrive as JSON too: show them.
    if m.get("reason") == "compiler-message" and m["message"].get("level") == "error":
        sys.stderr.write(m["message"].get("rendered") or "")
    if m.get("reason") == "compiler-artifact" and m.get("target", {}).get("name") == os.environ["TEST"] and m.get("executable"):
        print(m["executable"])
'
}

# Sets RTD_BIN, SIM_BIN, JOG_BIN, CONFORMANCE_BIN, PROBE_BIN.
build_binaries() {
    log "building rtd, joint-sim, jog (release), rtd-can's vcan conformance test and the VM probe"
    (cd "$REPO" && cargo build --release --locked -p rtd -p rtd-joint-sim) >&2 || die "cargo build failed"
    # jog without its `remote` feature: the guest talks to its own daemon, and a release build of Zenoh
    # would add tens of minutes to CI for nothing the VM uses.
    (cd "$REPO" && cargo build --release --locked -p rtd-jog --no-default-features --bin jog) >&2 \
        || die "cargo build of jog failed"
    RTD_BIN="$TARGET/release/rtd"
    SIM_BIN="$TARGET/release/joint-sim"
    JOG_BIN="$TARGET/release/jog"
    CONFORMANCE_BIN=$(test_executable rtd-can vcan --features conformance) || die "building rtd-can's vcan test failed"
    # tests/tests/vm.rs: its guest probe prints the daemon's CAN counters.
    PROBE_BIN=$(test_executable rtd-tests vm) || die "building tests/tests/vm.rs failed"
    for b in "$RTD_BIN" "$SIM_BIN" "$JOG_BIN" "$CONFORMANCE_BIN" "$PROBE_BIN"; do
        [ -n "$b" ] && [ -x "$b" ] || die "build produced no executable '$b'"
    done
}

# --- 4. initramfs -----------------------------------------------------------------------------------
# Copies an executable and every shared library it needs (ldd) plus the loader into the root $1.
copy_with_libs() {
    local root=$1 src=$2 dest=$3 lib
    install -D -m 0755 "$src" "$root$dest"
    # Debug info triples the initramfs and buys nothing in the guest (panics still name functions).
    if command -v strip >/dev/null; then strip --strip-debug "$root$dest"; fi
    # ldd prints "name => /path (addr)" and the loader as "/lib64/ld-linux-x86-64.so.2 (addr)".
    for lib in $(ldd "$src" 2>/dev/null | grep -o '/[^ ]*' || true); do
        [ -e "$root$lib" ] || install -D -m 0755 "$(readlink -f "$lib")" "$root$lib"
    done
}

build_initramfs() {
    local root="$WORK/root" m src
    rm -rf "$root"
    mkdir -p "$root"/{bin,sbin,proc,sys,dev,tmp,etc/rtd,opt/rtd/bin,lib/modules/can}
    install -m 0755 /bin/busybox "$root/bin/busybox"
    # /init's interpreter must exist before it runs `busybox --install`.
    ln -s busybox "$root/bin/sh"
    install -m 0755 "$HERE/init.sh" "$root/init"
    install -m 0644 "$HERE/vcan.toml" "$root/etc/rtd/vcan.toml"
    for m in net/can/can net/can/can-raw drivers/net/can/dev/can-dev drivers/net/can/vcan; do
        src=$(find "$MODULES/kernel/$(dirname "$m")" -maxdepth 1 -name "$(basename "$m").ko*" | head -n 1)
        [ -n "$src" ] || die "module $m not found under $MODULES"
        case "$src" in
        *.ko) cp "$src" "$root/lib/modules/can/" ;;
        *.ko.xz) xz -dc "$src" >"$root/lib/modules/can/$(basename "$m").ko" ;;
        *.ko.zst) zstd -qdc "$src" >"$root/lib/modules/can/$(basename "$m").ko" ;;
        *) die "unknown module compression: $src" ;;
        esac
    done
    copy_with_libs "$root" "$RTD_BIN" /opt/rtd/bin/rtd
    copy_with_libs "$root" "$SIM_BIN" /opt/rtd/bin/joint-sim
    copy_with_libs "$root" "$JOG_BIN" /opt/rtd/bin/jog
    copy_with_libs "$root" "$CONFORMANCE_BIN" /opt/rtd/bin/rtd-can-vcan-conformance
    copy_with_libs "$root" "$PROBE_BIN" /opt/rtd/bin/rtd-vm-probe
    for tool in candump cansend cangen; do
        copy_with_libs "$root" "$(command -v "$tool")" "/usr/bin/$tool"
    done
    (cd "$root" && find . | cpio -o -H newc --quiet | gzip -1) >"$WORK/initrd.gz"
    log "initramfs $(du -h "$WORK/initrd.gz" | cut -f1)"
}

# --- 5. boot ----------------------------------------------------------------------------------------
boot() {
    CONSOLE="$WORK/console.log"
    log "booting ($ACCEL, host timeout ${TIMEOUT}s); console in $CONSOLE"
    # -no-reboot + panic=-1: a kernel panic ends qemu instead of looping. stdin is /dev/null so qemu
    # never waits on a terminal.
    set +e
    timeout --kill-after=10 "$TIMEOUT" qemu-system-x86_64 -accel "$ACCEL" -m 1024 -smp 2 \
        -kernel "$KERNEL" -initrd "$WORK/initrd.gz" \
        -append "console=ttyS0 panic=-1 quiet loglevel=4" \
        -nographic -no-reboot -monitor none -serial stdio </dev/null 2>&1 |
        tr -d '\r' | tee "$CONSOLE" |
        awk '/^RTD-VM-CAPTURE-BEGIN/ { print; skip = 1; next } /^RTD-VM-CAPTURE-END/ { skip = 0 } !skip'
    local status=("${PIPESTATUS[@]}")
    set -e
    QEMU_RC=${status[0]}
    return 0
}

# --- 6. results -------------------------------------------------------------------------------------
# Decodes every expected capture block of the console log (and any other the guest sent) with the DBC;
# one decode-<name> result line each in $WORK/decode.log. A capture that is missing, empty or does not
# decode is a failure (status 1).
decode_captures() {
    local name status=0 sent names=()
    : >"$WORK/decode.log"
    sent=$(sed -n 's/^RTD-VM-CAPTURE-BEGIN name=\([a-z0-9-]*\).*/\1/p' "$CONSOLE")
    names=("${EXPECTED_CAPTURES[@]}")
    for name in $sent; do
        [[ " ${names[*]} " == *" $name "* ]] || names+=("$name")
    done
    for name in "${names[@]}"; do
        decode_capture "$name" || status=1
    done
    return "$status"
}

# Decodes capture $1 and records its result line; status 1 if it is missing, empty or bad.
decode_capture() {
    local name=$1 file="$WORK/capture-$1.log" result
    sed -n "/^RTD-VM-CAPTURE-BEGIN name=$name\$/,/^RTD-VM-CAPTURE-END name=$name\$/p" "$CONSOLE" >"$file.raw"
    if ! grep -q "^RTD-VM-CAPTURE-BEGIN name=$name\$" "$file.raw" || ! grep -q "^RTD-VM-CAPTURE-END name=$name\$" "$file.raw"; then
        result="status=fail detail=capture missing or cut off in the console log"
    else
        sed '1d;$d' "$file.raw" >"$file"
        log "decoding capture $name ($(wc -l <"$file") frames) with drivers/can/rtd_joint.dbc"
        # Every MotorCommand must carry the watchdog the daemon was configured with; the move's capture
        # must show the drive enabled with current, and end (the sim frozen) with zero current.
        local checks=(--watchdog-ms "$(awk -F' *= *' '$1 == "watchdog_ms" { print $2; exit }' "$HERE/vcan.toml")")
        [ "$name" = daemon-move ] && checks+=(--expect-motion --final-zero-current 5)
        if [ ! -s "$file" ]; then
            result="status=fail detail=the capture holds no frames"
        elif python3 "$HERE/decode_capture.py" "$REPO/drivers/can/rtd_joint.dbc" "$file" "${checks[@]}" >&2; then
            result="status=pass detail=host decoded the capture with the DBC"
        else
            result="status=fail detail=decode_capture.py failed (its output is above)"
        fi
    fi
    rm -f "$file.raw"
    echo "RTD-VM-RESULT name=decode-$name $result" | tee -a "$WORK/decode.log"
    [[ $result == status=pass* ]]
}

summarize() {
    local failed=0 name line
    echo
    echo "==== VM summary ($(basename "$KERNEL"), $ACCEL) ===="
    for name in "${EXPECTED[@]}"; do
        line=$(grep -m 1 "^RTD-VM-RESULT name=$name " "$CONSOLE" || true)
        if [ -z "$line" ]; then
            printf '  %-20s MISSING (guest never reported it)\n' "$name"
            failed=1
        else
            printf '  %-20s %s\n' "$name" "${line#RTD-VM-RESULT name=$name }"
            [[ $line == *" status=pass "* ]] || failed=1
        fi
    done
    while read -r line; do
        name=${line#RTD-VM-RESULT name=}
        name=${name%% *}
        printf '  %-20s %s\n' "$name" "${line#RTD-VM-RESULT name=$name }"
        [[ $line == *" status=pass "* ]] || failed=1
    done < <(grep '^RTD-VM-RESULT name=decode-' "$WORK/decode.log" || true)
    for name in "${EXPECTED_CAPTURES[@]}"; do
        if ! grep -q "^RTD-VM-RESULT name=decode-$name status=pass " "$WORK/decode.log"; then
            grep -q "^RTD-VM-RESULT name=decode-$name " "$WORK/decode.log" ||
                printf '  %-20s MISSING (capture %s was never decoded)\n' "decode-$name" "$name"
            failed=1
        fi
    done
    if ! grep -q '^RTD-VM-DONE' "$CONSOLE"; then
        echo "  guest did not finish (qemu exit $QEMU_RC; 124 = killed by the ${TIMEOUT}s timeout)"
        tail -n 20 "$CONSOLE" | sed 's/^/  console: /'
        failed=1
    fi
    if [ "$failed" = 0 ]; then echo "VM: all scenarios passed"; else echo "VM: FAILED"; fi
    return "$failed"
}

main() {
    mkdir -p "$WORK"
    ensure_packages
    python3 -c 'import cantools' 2>/dev/null || die "python3 module cantools missing (pip install cantools)"
    fetch_kernel
    build_binaries
    build_initramfs
    boot
    check_results
}

# Decodes the captures, then prints the summary; status 1 if anything failed (a scenario, a capture, the
# guest), which set -e turns into the script's exit status.
check_results() {
    local decoded=0
    decode_captures || decoded=1
    summarize || return 1
    return "$decoded"
}

# Sourced (tests/tests/vm.rs checks check_results on made-up console logs): define, do not run.
if [[ ${BASH_SOURCE[0]} == "$0" ]]; then
    main "$@"
fi
