#!/usr/bin/env bash
# After probe 29as's rule had passed and the reported tables had run (a measurement, no rule):
# the blended fine stage on validation seed 9 under `realistic` (240 trials), against the
# shipped pair's table of probe 29ai on the same seed (runs/probe29ai/s9-calibrated-realistic).
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} r=runs/probe29as
G=models/cpu/global-siamese.safetensors L=models/cpu/local-siamese.safetensors
F=models/cpu/local-fine-siamese.safetensors
[[ -f $r/s9-realistic/table2.json ]] || $clf eval --table2 --seed 9 --trials 120 --shift realistic \
  --siamese-global $G --siamese-local $L --siamese-fine $F --fine-crop 116 --fine-blend \
  --out $r/s9-realistic > $r/s9-realistic.log 2>&1
echo PROBE29AS-SEED9-REALISTIC DONE
