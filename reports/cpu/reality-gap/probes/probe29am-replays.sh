#!/usr/bin/env bash
# Which families of `realistic` the two seed-8 night trials that end over a distractor need
# (125, 131 of `clf eval --table2 --seed 8 --trials 300 --shift realistic`, the shipped pair):
# each replayed with `clf servo --trial 8/K` (step for step at Table II's period) under the
# preset with one group of families set to 0. Prints the outcome, the steps and the tool's
# distance from the goal cube in the table plane (cm). Usage: probe29am-replays.sh TABLE2_OUT
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} M=models/cpu run=${1:?the realistic seed-8 Table II folder}
for t in 125 131; do
  f=$run/failures/siam-night-$t
  for v in realistic "realistic,camera_mm=0,camera_deg=0,focal_pct=0,principal_px=0,distortion_k1=0" \
    "realistic,camera_mm=0,camera_deg=0" "realistic,camera_mm=0" "realistic,camera_deg=0" \
    "realistic,focal_pct=0,principal_px=0" "realistic,distortion_k1=0" \
    "realistic,latency_ms=0,lag_ms=0,jitter_ms=0" "realistic,noise=0,exposure=0,white_balance=0,jpeg=0" \
    "realistic,blur=0" "realistic,light=0" "realistic,encoder_deg=0,cube_mm=0"; do
    out=$(mktemp -d)
    $clf servo --sim --global $M/global-siamese.safetensors --local $M/local-siamese.safetensors \
      --scene $f/scene.toml --trial 8/$t --shift "$v" --no-animation --force --out $out > /dev/null 2>&1
    python3 -c "import json, math, sys; a = json.load(open('$out/summary.json')); e = a['pose_error']; print('night $t', '$v', a['outcome'], a['steps'], 'steps', round(math.hypot(e['x_cm'], e['y_cm']), 1), 'cm')"
    rm -rf $out
  done
done
