#!/usr/bin/env bash
# Probe 29ak's check of where the global network stalls: each timeout of a Table II run's
# failures/ restarted from its last θ (the scene file's start_theta replaced), driven by the
# oracle (the exact cLf's gradient) through the same safety filter at Table II's period.
# If the oracle grasps from there, the stall is the network's gradient, not the filter or the
# arm's reach. Usage: probe29ak-oracle-from-stall.sh TABLE2_OUT [WORK_DIR]
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} run=${1:?a clf eval --table2 --out folder} w=${2:-runs/probe29ak/oracle-from-stall}
mkdir -p "$w"
for f in "$run"/failures/siam-*; do
  grep -q '"outcome": "timeout"' "$f/summary.json" || continue
  t=$(basename "$f")
  python3 - "$f" "$w/$t.toml" <<'PY'
import json, re, sys
f, out = sys.argv[1], sys.argv[2]
last = json.loads(open(f + "/trace.jsonl").read().strip().split("\n")[-1])
s = open(f + "/scene.toml").read()
theta = ", ".join(repr(x) for x in last["theta"])
open(out, "w").write(re.sub(r"start_theta = \[[^\]]*\]", f"start_theta = [{theta}]", s, flags=re.S))
PY
  lighting=$(echo "$t" | cut -d- -f2)
  $clf servo --sim --policy oracle --scene "$w/$t.toml" --lighting "$lighting" \
    --period 0.02857142857142857 --no-animation --force --out "$w/$t" > "$w/$t.log" 2>&1
  python3 -c "import json; s=json.load(open('$w/$t/summary.json')); print('$t', s['outcome'], s['steps'], 'steps:', s['reason'])"
done
