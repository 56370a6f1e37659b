#!/usr/bin/env bash
# Issue 17's depth story on the simulator's model, as far as it is built: "the arm goes from the surface to
# 1000 m". For the joint at rated depth (the oil loss K_d of rtd-model's rated_depth_oil_damping(80), the
# μ section of docs/design.md), it designs a controller by D-K iteration (joint-design synthesize --method dk,
# reduced to order 4), checks that rtd --check-config accepts its snippet in config/sim.toml, and runs the
# paper's 3π/2 move with it on the nominal and 20 random plants, dry and oil, without the disturbance
# observer (rtd's plant_sweep example on the engine and the simulated joint), beside K_r alone and K_r with
# the observer at 800 rad/s. Prints the counts of plants that meet <= 0.5 % overshoot and ±0.5 % settling in
# <= 0.76 s, and leaves every report in $OUT (default a fresh temporary directory).
#
# Not in it (not built yet): the recording at depth (rtd --sim + rtd-log record + jog excite) and
# joint-design identify on it; the plant here is the model's, not an identified one.
#
# Usage: tools/joint-design/scripts/depth_story.sh           (PROFILE=debug for a debug build)
set -euo pipefail
cd "$(dirname "$0")/../../.."
profile=${PROFILE:-release}
flag=()
[[ $profile == release ]] && flag=(--release)
out=${OUT:-$(mktemp -d)}
mkdir -p "$out"
cargo build -q "${flag[@]}" -p joint-design --bin joint-design
cargo build -q "${flag[@]}" -p rtd --bin rtd --example plant_sweep
bin=target/$profile

cat > "$out/oil.toml" <<TOML
random_plants = 0
horizon_s = 1.0

[joint]
inertia_kgm2 = 9.6e-6
torque_constant_nm_per_a = 0.132
viscous_damping_nms_per_rad = 2e-5
gear_ratio = 80.0
oil_damping_nms_per_rad = 0.0111073067569038
TOML
"$bin/joint-design" --json synthesize --method dk --order 4 --params "$out/oil.toml" > "$out/dk.json"
python3 - "$out" <<'PY'
import json, sys, pathlib
out = pathlib.Path(sys.argv[1])
v = json.loads((out / "dk.json").read_text())
c = v["controller"]
(out / "controller.arg").write_text(
    ",".join(repr(x) for x in c["numerator"]) + "/" + ",".join(repr(x) for x in c["denominator"]))
snippet = v["discretize"]["config_snippet"]
take = {k: next(l for l in snippet.splitlines() if l.startswith(k))
        for k in ("period_us = ", "numerator = ", "denominator = ")}
sim = pathlib.Path("config/sim.toml").read_text().splitlines()
cfg = [next((take[k] for k in take if l.startswith(k)), l) for l in sim]
(out / "rtd.toml").write_text("\n".join(cfg) + "\n")
for s in v["dk"]["steps"]:
    print(f"D-K iteration {s['iteration']}: γ {s['gamma']:.4f}, order {s['order']}, "
          f"RS μ {s['rs'][0]:.4f}, RP μ {s['rp'][0]:.4f}")
for m in v["mu"]:
    rp = m["rp"][0] if m["rp"] else float("nan")
    rs = m["rs"][0] if m["rs"] else float("nan")
    print(f"{m['controller']} (order {m['order']}): RS μ {rs:.4f}, RP μ {rp:.4f}")
PY
"$bin/rtd" --check-config "$out/rtd.toml" > "$out/check.txt"
echo "rtd --check-config accepts the D-K controller ($out/rtd.toml)"
"$bin/examples/plant_sweep" --controller "$(cat "$out/controller.arg")" > "$out/sweep_dk.md"
"$bin/examples/plant_sweep" --observer 800 --summary > "$out/sweep_kr_observer.md"
echo "3π/2 move, D-K controller (order 4), no observer:"
grep "random plants meet" "$out/sweep_dk.md"
echo "K_r alone and K_r + observer (800 rad/s):"
grep -i "meet" "$out/sweep_kr_observer.md"
echo "reports in $out"
