#!/usr/bin/env bash
# One fuzz campaign, the one whose figures docs/reliability.md quotes: fuzz TARGET from its committed
# corpus for at most SECONDS or RUNS executions (whichever ends first), then print one table row:
# target, executions, exec/s, time, corpus (files/bytes), coverage/features, crashes, hangs.
# Usage: fuzz/campaign.sh TARGET SECONDS [RUNS]   (from the repository root; cargo-fuzz installed)
set -euo pipefail
cd "$(dirname "$0")"
target=$1 secs=$2 runs=${3:--1}
export RUSTC_BOOTSTRAP=1
work=corpus-work/$target
mkdir -p "$work" logs
log=logs/$target.log
start=$(date +%s)
status=0
cargo fuzz run -O -a "$target" "$work" "corpus/$target" -- \
    -max_total_time="$secs" -runs="$runs" -timeout=10 -rss_limit_mb=4096 -malloc_limit_mb=256 -print_final_stats=1 \
    > "$log" 2>&1 || status=$?
elapsed=$(( $(date +%s) - start ))
done_line=$(grep -E '^#[0-9]+[[:space:]]+(DONE|pulse|NEW|REDUCE)' "$log" | tail -n 1)
execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log")
rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log")
cov=$(sed -nE 's/.* cov: ([0-9]+) ft: ([0-9]+).*/\1 \/ \2/p' <<<"$done_line")
corp=$(sed -nE 's/.* corp: ([0-9]+\/[0-9A-Za-z]+).*/\1/p' <<<"$done_line")
# (find, not ls: with no file, ls fails and pipefail would end the script before its row)
# (an input over -malloc_limit_mb leaves an oom- file: a crash too, since the limit is the replay test's bound)
crashes=$(find artifacts/"$target" -maxdepth 1 \( -name 'crash-*' -o -name 'oom-*' \) 2>/dev/null | wc -l)
hangs=$(find artifacts/"$target" -maxdepth 1 -name 'timeout-*' 2>/dev/null | wc -l)
echo "| \`$target\` | ${execs:-?} | ${rate:-?} | ${elapsed} s | $corp | $cov | $crashes | $hangs | exit $status |"
