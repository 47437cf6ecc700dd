#!/usr/bin/env bash
# Probe 29s (validation seeds 8 and 5): probe 29r's 96 px local network handed control where
# the 130 px control hands it. 29r's tighter crop cut the non-grasps under the local network
# from 10 to 4 of 600 but lowered the calibrated hand-over (zeta 0.20 instead of 0.33, since
# the cube must lie whole in the smaller view), and the global network then timed out above it
# in 15 trials instead of 5. Here the 96 px network runs with its own calibration except zeta,
# which is the control's 0.332 (rho and the convergence value stay 29r's): the swap fires where
# it did with the 130 px view, the cube at first perhaps not whole in the tighter one.
#
# Rule, written before any cell ran: as 29r's, against 29r's control (C5c): a gain on seed 8
# unshifted (600 trials) at McNemar p <= 0.1, and at most 2 trials lost net on seed 5 under
# `realistic` (120 trials).
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} r=runs/probe29r p=reports/cpu/reality-gap/probes
G=models/cpu/global-siamese.safetensors L=$r/crop96-f16.safetensors T=$r/crop96-zeta-control.thresholds.json
python3 - "$r/crop96-f16.thresholds.json" "$r/control2-f16.thresholds.json" "$T" <<'PY'
import json, sys
t = json.load(open(sys.argv[1]))
t["zeta"] = json.load(open(sys.argv[2]))["zeta"]
json.dump(t, open(sys.argv[3], "w"), indent=2)
PY
sim=(--sim-config $p/crop96.toml)
out=$r/seed8-crop96-zeta; [[ -f $out/table2.json ]] || $clf eval --table2 --seed 8 --trials 300 --siamese-global $G \
  --siamese-local $L --thresholds $T "${sim[@]}" --out $out --force > $out.log 2>&1
out=$r/seed5-crop96-zeta-realistic; [[ -f $out/table2.json ]] || $clf eval --table2 --seed 5 --trials 60 --siamese-global $G \
  --siamese-local $L --thresholds $T "${sim[@]}" --shift realistic --out $out --force > $out.log 2>&1
echo PROBE29S DONE
