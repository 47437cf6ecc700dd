#!/usr/bin/env bash
# After probe 29aq's rule failed (a measurement, no rule): the 116 px fine stage on validation
# seed 9 unshifted (600), against the shipped pair's table of probe29ap-seed9.sh (same binary).
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} r=runs/probe29aq
G=models/cpu/global-siamese.safetensors L=models/cpu/local-siamese.safetensors F=$r/fine116-f16.safetensors
[[ -f $r/s9/table2.json ]] || $clf eval --table2 --seed 9 --trials 300 --siamese-global $G \
  --siamese-local $L --siamese-fine $F --fine-crop 116 --out $r/s9 > $r/s9.log 2>&1
echo PROBE29AQ-SEED9 DONE
