#!/usr/bin/env bash
# The EP coverage issue's goals, measured side by side through the tool: for each built-in scene
# and Sponza at spacing 8 and 4 (walkable EPs 2..20, draft bake; ../shared/scenes), with the
# luminance and the chrominance criterion at the 3% tolerance, one run with the old default
# (--eps 4000: a fixed count, no gate) and one with the new (--eps auto and the validation gate).
# Prints a Markdown table: kept probes, EPs, training and validation errors, whether validation
# <= tolerance + 0.5 points (the goal), and the share of the run's time the EP stage and the
# gate took (goal: at most 25% on Sponza at spacing 8).
# Usage: benchmarks/validation_gate.sh [PROBEPLACE_BINARY] [CASE...]   (cases: cornell-box
# two-rooms courtyard sponza-8 sponza-4; default all). Takes about 40 minutes on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${1:-build/release/examples/probeplace}
shift || true
cases=("$@")
[ ${#cases[@]} -gt 0 ] || cases=(cornell-box two-rooms courtyard sponza-8 sponza-4)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
sponza=${PROBEPLACE_SHARED_SCENES:-../shared/scenes}/sponza/sponza.obj
cat > "$work/sponza.json" <<JSON
{ "name": "sponza", "meshes": [ { "file": "$(realpath -m "$sponza")" } ],
  "lights": [ { "type": "sun", "direction": [-0.3, -1.0, -0.15], "irradiance": [8, 7.44, 6.56], "angular_radius": 0.27 } ],
  "sky": { "type": "constant", "radiance": [0.35, 0.45, 0.65] },
  "probe_volumes": [ { "min": [-188.1, -8.64, -114.28], "max": [175.99, 138.94, 106.54] } ],
  "bake": { "bounces": 3 } }
JSON
echo "| case | criterion | EPs | dense | kept | EPs used | training % | validation % | within 3.5 | EP stage + gate, % of run |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for c in "${cases[@]}"; do
  case $c in
    sponza-*) [ -f "$sponza" ] || { echo "| $c | skipped: $sponza is absent |"; continue; }
              args=("$work/sponza.json" --spacing "${c#sponza-}" --ep-source walkable --walkable-band 2,20 --bake-quality draft) ;;
    *) args=(--builtin "$c") ;;
  esac
  for criterion in luminance chrominance; do
    for eps in 4000 auto; do
      out="$work/$c-$criterion-$eps"
      "$bin" run "${args[@]}" --criterion "$criterion" --eps "$eps" --out "$out" > "$out.log" 2>&1 ||
        { echo "| $c | $criterion | $eps | failed: $(tail -1 "$out.log") |"; continue; }
      python3 - "$out/report.json" "$c" "$criterion" "$eps" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
t = r["timings_s"]
total = sum(t.values())
gate = r.get("validation_gate", {}).get("seconds", 0.0)
share = 100.0 * (t.get("evaluation points", 0.0) + gate) / total
v = r["validation_error_percent"]
print(f"| {sys.argv[2]} | {sys.argv[3]} | {sys.argv[4]} | {r['input_probes']} | {r['kept_probes']} | {r['evaluation_points']} "
      f"| {r['error_percent']:.3f} | {v:.3f} | {'yes' if v <= 3.5 else 'NO'} | {share:.1f} of {total:.0f} s |")
PY
    done
  done
done
