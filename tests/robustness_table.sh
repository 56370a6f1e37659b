#!/usr/bin/env bash
# docs/robustness.md's result tables are what `plant_sweep` prints, digit for digit: the engine's behaviour on the
# paper's move over the nominal and 20 random plants, dry and oil-filled, has not changed (issue 13). A change that
# moves a figure on purpose regenerates the section (`cargo run --release -p rtd --example plant_sweep`) in the same
# commit. Usage: tests/robustness_table.sh (from anywhere; builds the example in release).
set -euo pipefail
cd "$(dirname "$0")/.."
out=$(mktemp)
trap 'rm -f "$out"' EXIT
cargo run --locked --release -q -p rtd --example plant_sweep > "$out"
python3 - "$out" docs/robustness.md <<'PY'
import sys

def table_lines(lines):
    return [l for l in lines if l.startswith("|") or l.startswith("### ") or " random plants meet" in l]

printed = table_lines(open(sys.argv[1], encoding="utf-8").read().splitlines())
doc = open(sys.argv[2], encoding="utf-8").read().splitlines()
start = next(i for i, l in enumerate(doc) if l.startswith("### K_d"))
documented = table_lines(doc[start:])[: len(printed)]
if len(printed) < 40:
    sys.exit(f"plant_sweep printed only {len(printed)} table lines")
bad = [(k, p, d) for k, (p, d) in enumerate(zip(printed, documented)) if p != d]
if bad or len(documented) != len(printed):
    for k, p, d in bad[:10]:
        print(f"line {k}:\n  printed:    {p}\n  documented: {d}")
    sys.exit(f"{len(bad)} of {len(printed)} table lines differ from docs/robustness.md")
print(f"docs/robustness.md: {len(printed)} table lines, all as plant_sweep prints them")
PY
