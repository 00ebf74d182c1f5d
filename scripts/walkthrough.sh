#!/usr/bin/env bash
# The README's curl walkthrough, runnable: bash scripts/walkthrough.sh [BASE_URL]
# Needs a running service (cargo run --release -- serve) and python3 for JSON.
set -euo pipefail
cd "$(dirname "$0")/.."
BASE=${1:-http://127.0.0.1:8080}
json() { python3 -c "import json,sys; d=json.load(sys.stdin); print($1)"; }

echo "== 1. the 15 measures of a recording"
curl -sf -X POST -H 'Content-Type: text/csv' --data-binary @examples/data/center-normal-60s.csv \
  "$BASE/v1/measures" | json 'd["measures"]'

echo "== 2. queue a fit of the recording (spectral, debiased likelihood by default; K_P, K_D, tau_d, K_I, K_N free)"
FIT=$(curl -sf -X POST -H 'Content-Type: text/csv' --data-binary @examples/data/center-normal-60s.csv \
  "$BASE/v1/fits" | json 'd["id"]')
echo "fit $FIT"

echo "== 3. poll it until it has finished"
for _ in $(seq 1 300); do
  STATUS=$(curl -sf "$BASE/v1/fits/$FIT" | json 'd["status"]')
  [ "$STATUS" = queued ] || [ "$STATUS" = running ] || break
  sleep 1
done
echo "status $STATUS"
[ "$STATUS" = succeeded ]

echo "== 4. the estimate with its 95 % intervals, and the recording's measures beside the model's"
curl -sf "$BASE/v1/fits/$FIT" | json 'd["result"]["params"]'
curl -sf "$BASE/v1/fits/$FIT" | json '"\n".join("%-6s %.4f [%.4f, %.4f]" % (k, d["result"]["params"][k], v["lo"], v["hi"]) for k, v in d["result"]["confidence"].items() if k != "level")'
curl -sf "$BASE/v1/fits/$FIT" | json 'd["result"]["goodness_of_fit"]'
curl -sf "$BASE/v1/fits/$FIT" | json '"\n".join("%-6s target %8.4f simulated %8.4f ratio %.3f" % (r["measure"], r["target"], r["simulated"], r["ratio"]) for r in d["result"]["residuals"])'

echo "== 5. queue a fit of reported measures, then cancel it"
LONG=$(curl -sf -X POST -H 'Content-Type: application/json' \
  -d '{"target": {"protocol": "full-record", "measures": {"MD": 2.2, "RMS": 2.8, "MV": 5.9, "DS": 2.35, "MFREQ": 0.47}}, "options": {"replicates": 4}}' \
  "$BASE/v1/fits" | json 'd["id"]')
curl -sf -X POST "$BASE/v1/fits/$LONG/cancel" | json 'd["status"]'
for _ in $(seq 1 30); do
  STATUS=$(curl -sf "$BASE/v1/fits/$LONG" | json 'd["status"]')
  [ "$STATUS" = cancelled ] && break
  sleep 0.5
done
echo "status $STATUS"
[ "$STATUS" = cancelled ]

echo "== 6. a bad upload is a problem+json that names the line and column"
printf 'time_s,cop_ap_mm\n0.00,1.0\n0.01,oops\n' | curl -s -X POST -H 'Content-Type: text/csv' --data-binary @- "$BASE/v1/measures"
echo
