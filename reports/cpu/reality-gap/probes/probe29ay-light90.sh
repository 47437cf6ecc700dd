#!/usr/bin/env bash
# Probe 29ay (validation seed 8, a measurement; it decides nothing): the robustness sweep of the
# hue-stage networks (reports/cpu/reality-gap/robustness, seed 2019) has the unseen light
# turned 90° cost the Siamese pair 5 of 30 trials against 1 for the networks before the stage.
# Is the narrowed hue jitter (±0.02 instead of ±0.1) the cause? The same shift on seed 8, 60
# trials a lighting, for three Siamese pairs that differ in that alone or in the colour data:
# the networks before the hue stage (models/cpu at commit b9ac82b, extracted to /tmp/bh),
# probe 29au's (hard negatives, the paper's jitter ±0.1) and the shipped ones (29av: hard
# negatives, ±0.02). Each with its own calibrations and the blended fine stage.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} r=runs/probe29ay bh=/tmp/bh/models/cpu
mkdir -p $r
[[ -f $bh/local-siamese.thresholds.json ]] || {
  mkdir -p $bh
  for f in global-siamese local-siamese local-fine-siamese; do for e in safetensors json; do
    git show b9ac82b:models/cpu/$f.$e > $bh/$f.$e; done; done
  for f in local-siamese local-fine-siamese; do git show b9ac82b:models/cpu/$f.thresholds.json > $bh/$f.thresholds.json; done
}
table() {  # out global local fine
  [[ -f $1/table2.json ]] || $clf eval --table2 --seed 8 --trials 60 --siamese-global $2 --siamese-local $3 \
    --siamese-fine $4 --fine-crop 116 --fine-blend --threads 1 --shift light=90 --out $1 --force > $1.log 2>&1
}
table $r/before-hue $bh/global-siamese.safetensors $bh/local-siamese.safetensors $bh/local-fine-siamese.safetensors &
table $r/29au runs/probe29au/global-f16.safetensors runs/probe29au/local-f16.safetensors runs/probe29au/fine-f16.safetensors
wait
table $r/shipped models/cpu/global-siamese.safetensors models/cpu/local-siamese.safetensors models/cpu/local-fine-siamese.safetensors
for x in 29au shipped; do scripts/compare-table2 $r/before-hue/table2.json $r/$x/table2.json; done | tee $r/compare.md
echo PROBE29AY DONE
