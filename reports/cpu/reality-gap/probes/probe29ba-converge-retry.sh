#!/usr/bin/env bash
# Probe 29ba (validation seeds 8 and 9): the convergence check as a second reach
# (`hotswap.converge_check = "retry"`). Probe 29az ("refuse") took both seed-8 `realistic`
# trials off the distractors (night 131 grasps after its retreat) but its refusals also fall
# on convergences at the goal cube: the global V-hat there reads up to 0.67 under the preset
# (above zeta + rho = 0.359 on 12 of 300 night trials, 15 of 300 day), and where the second
# convergence is refused too (night 241, 271; day 227, 241, 271; seed 9 day 182) the run ends
# in a safe stop the shipped pair grasps. Most refused trials grasp after the retreat, nearer
# the cube than before (0.4-1.0 cm against 0.5-3.8 cm). "retry" refuses only while a retreat
# is left; the second convergence stands. The level is the same zeta + rho: nothing tuned.
#
# Rule, written before any of its tables ran: "retry" becomes the default only if, paired with
# the shipped pair's tables with the check off (probe 29av's s8-night-realistic, s9-day,
# s9-night; probe 29az's s8-day-realistic-off), (1) on seed 8 under `realistic` no trial ends
# over a distractor in either lighting, and each lighting grasps no fewer and diverges no
# more; (2) on seed 9 unshifted (600) it loses at most 2 trials net. Otherwise an ablation
# row, and the option stays off.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} M=models/cpu r=runs/probe29ba base=runs/probe29av
mkdir -p $r
printf '[hotswap]\nconverge_check = "retry"\n' > $r/retry.toml
table() {  # out seed extra...
  local o=$1 seed=$2; shift 2
  [[ -f $o/table2.json ]] || $clf eval --table2 --seed $seed --trials 300 --config $r/retry.toml \
    --siamese-global $M/global-siamese.safetensors --siamese-local $M/local-siamese.safetensors \
    --siamese-fine $M/local-fine-siamese.safetensors --fine-crop 116 --fine-blend --threads 1 "$@" \
    --out $o --force > $o.log 2>&1
}
table $r/s8-night-realistic 8 --shift realistic --lighting night &
table $r/s8-day-realistic 8 --shift realistic --lighting day
wait
table $r/s9-day 9 --lighting day &
table $r/s9-night 9 --lighting night
wait
for t in s8-night-realistic s9-day s9-night; do
  scripts/compare-table2 $base/$t/table2.json $r/$t/table2.json | tee $r/$t-compare.md
done
scripts/compare-table2 runs/probe29az/s8-day-realistic-off/table2.json $r/s8-day-realistic/table2.json | tee $r/s8-day-realistic-compare.md
echo PROBE29BA DONE
