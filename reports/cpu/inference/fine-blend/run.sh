#!/usr/bin/env bash
# The closed loop (`clf servo --sim`, period auto, animation on) with the shipped pair alone and
# with the blended fine stage, alternated five times on each scene; medians of the rate
# (docs/speed.md "What the blended fine stage costs"). OUT: where the runs go.
cd "$(dirname "$0")/../../../.."
out=${OUT:-/tmp/fine-blend-loop}; mkdir -p "$out"
G=models/cpu/global-siamese.safetensors L=models/cpu/local-siamese.safetensors F=models/cpu/local-fine-siamese.safetensors
for r in 1 2 3 4 5; do
  for scene in demo low-start; do
    target/release/clf servo --sim --global $G --local $L --scene configs/scenes/$scene.toml --out $out/pair-$scene-$r --force > /dev/null 2>&1
    target/release/clf servo --sim --global $G --local $L --fine $F --fine-crop 116 --fine-blend --scene configs/scenes/$scene.toml --out $out/blend-$scene-$r --force > /dev/null 2>&1
  done
done
OUT_DIR="$out" python3 - <<'PY'
import json, os, statistics as st
out = os.environ['OUT_DIR']
for scene in ['demo','low-start']:
  for mode in ['pair','blend']:
    rows=[]
    for r in range(1,6):
      s=json.load(open(f'{out}/{mode}-{scene}-{r}/summary.json'))
      tr=[json.loads(l) for l in open(f'{out}/{mode}-{scene}-{r}/trace.jsonl')]
      fine=sum(1 for t in tr if t.get('fine'))
      rows.append((s['rate_hz'], s['steps'], fine, s['outcome']))
    print(scene, mode, 'median Hz %.0f'%st.median(r[0] for r in rows), 'steps', rows[0][1], 'fine steps', rows[0][2], rows[0][3], [round(r[0]) for r in rows])
PY
