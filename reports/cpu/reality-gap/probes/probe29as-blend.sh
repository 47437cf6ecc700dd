#!/usr/bin/env bash
# Probe 29as (validation seeds 8 and 9): the shipped local network and probe 29aq's 116 px fine
# network blended below zeta_f instead of handed over (`--fine-blend`).
# The two local networks fail in different places: the shipped one stops between two cubes
# (its V-hat averages the two goals: 4 of seed 8's 8 failures, 17 of seed 9's 22), which the
# 116 px fine stage fixes (seed 8 3 -> 0, seed 9 8 of 17); the fine one rests 3-4 cm off along
# the camera's line of sight (its V-hat 0.009-0.013 there against the true 0.020-0.026), where
# the shipped one goes on to the grasp (5 trials on seed 8, 4 on seed 9). Below zeta_f the
# estimate is now the mean of both (V-hat and its gradient): a cLf where both are, whose
# stationary points off the goal need the two gradients to cancel. Nothing is trained: the
# fine network and its seed-7 calibration are probe 29aq's; the convergence value is the mean
# of the two calibrations' (0.0303 and 0.0253), fixed before any arm ran.
#
# Rule, written before any arm ran: the blend goes on to the reported seeds only if, paired
# with the shipped pair's tables of this lineage of binaries (the blend-off path unchanged),
# (a) seeds 8 and 9 unshifted together (1200 trials; controls runs/probe29ai/s8-calibrated,
# 592, and runs/probe29ap/s9-shipped, 578) gain at McNemar exact p <= 0.1 with fewer stops
# between two cubes, and (b) seed 8 under `realistic` (600; control
# runs/probe29al-s8-realistic-shipped, 575) loses at most 2 net with no divergence and no more
# trials over a distractor. Otherwise an ablation row.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} r=runs/probe29as
mkdir -p $r
G=models/cpu/global-siamese.safetensors L=models/cpu/local-siamese.safetensors
F=runs/probe29aq/fine116-f16.safetensors
run() {
  local tag=$1 seed=$2 threads=$3; shift 3
  [[ -f $r/$tag/table2.json ]] || $clf eval --table2 --seed $seed --trials 300 "$@" --threads $threads \
    --siamese-global $G --siamese-local $L --siamese-fine $F --fine-crop 116 --fine-blend \
    --out $r/$tag > $r/$tag.log 2>&1
}
run s8 8 1 & a=$!
run s9 9 1 & b=$!
wait $a; wait $b
run s8-realistic 8 2 --shift realistic
echo PROBE29AS DONE
