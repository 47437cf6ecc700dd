#!/usr/bin/env bash
# Probe 29ai (closed loop, no training): a later hand-over. The shipped pair's non-grasps on
# validation seeds are mostly stops between two cubes, and the approaches that end there begin
# with the local network taking over about 10 cm from both cubes (probe 29j's trial 138), where
# its descent leads to the spurious minimum between them. `clf thresholds` puts zeta at the
# midpoint between the global V-hat at the goal (q95 0.238 for the shipped pair) and the global
# V-hat with the cube outside the local crop (q05 0.425): 0.332. Here zeta is the first of those,
# the least level at which the swap still fires at the goal in 95 % of the calibration's states
# (the stall rule hands over in the rest), so the global network brings the tool nearer before
# the local one takes over. rho and the convergence value stay the calibrated ones.
#
# Rule, written before either table ran: the later hand-over becomes the calibration's rule
# only if, paired with the calibrated zeta on validation seed 8 unshifted (300 trials a
# lighting, Siamese pair), it gains at least 4 trials net with McNemar's exact p <= 0.1, and on
# validation seed 9 under `realistic` (120 a lighting) it loses at most 2 trials net, with no
# more divergences and no more trials over a distractor. Otherwise it is an ablation row.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} M=models/cpu r=runs/probe29ai
mkdir -p $r
python3 - "$M/local-siamese.thresholds.json" "$r/late.thresholds.json" <<'PY'
import json, sys
t = json.load(open(sys.argv[1]))
t["zeta"] = t["evidence"]["global_at_goal"]["q95"]
json.dump(t, open(sys.argv[2], "w"), indent=2)
PY
table() {
  local name=$1 th=$2; shift 2
  [[ -f $r/$name/table2.json ]] || $clf eval --table2 --siamese-global $M/global-siamese.safetensors \
    --siamese-local $M/local-siamese.safetensors --thresholds "$th" --out $r/$name "$@" > $r/$name.log 2>&1
}
table s8-calibrated $M/local-siamese.thresholds.json --seed 8 --trials 300
table s8-late $r/late.thresholds.json --seed 8 --trials 300
table s9-calibrated-realistic $M/local-siamese.thresholds.json --seed 9 --trials 120 --shift realistic
table s9-late-realistic $r/late.thresholds.json --seed 9 --trials 120 --shift realistic
echo PROBE29AI DONE
