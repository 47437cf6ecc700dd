#!/usr/bin/env bash
# Probe 29az (validation seeds 8 and 9): the convergence check (`hotswap.converge_check`,
# src/servo/control_loop/gate.rs, docs/servo.md "The convergence check"). The trials that end
# over a distractor (validation 8/131, and on the reported seed 2019 night 19) are the local
# network's convergence on a night-lit box next to the goal cube: five colour-data stages
# (H0-H4) have not moved them. With the check the global network runs once on the frame after
# the local network converges, and a convergence where its V-hat is above the pair's calibrated
# zeta + rho (0.359 for the shipped pair: models/cpu/local-siamese.thresholds.json, seed 7; its
# global V-hat at the goal has q95 0.227) is refused: the arm retreats home and reaches again
# while a retreat is left, else a safe stop. Nothing was tuned: the level is section III-D's
# hand-back level, fixed by the calibration. Before the rule one replay only, 8/131
# (`clf servo --trial 8/131`): "record" ends as the table did, a failed grasp over the box with
# the global V-hat at 0.662; "refuse" refuses there, retreats, converges at the cube with the
# global V-hat at 0.023 and grasps.
#
# Rule, written before any table ran: "refuse" becomes the default (configs/servo.toml and the
# built-in config) only if, paired with the shipped pair's tables with the check off (probe
# 29av's s8-night-realistic, s9-day, s9-night; and s8-day-realistic run here with the check
# off), (1) on seed 8 under `realistic` no trial ends over a distractor in either lighting,
# and each lighting grasps no fewer and diverges no more; (2) on seed 9 unshifted (600) it
# loses at most 2 trials net. Otherwise an ablation row and the option stays, off.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} M=models/cpu r=runs/probe29az base=runs/probe29av
mkdir -p $r
printf '[hotswap]\nconverge_check = "refuse"\n' > $r/refuse.toml
printf '[hotswap]\nconverge_check = "off"\n' > $r/off.toml
table() {  # out config seed extra...
  local o=$1 c=$2 seed=$3; shift 3
  [[ -f $o/table2.json ]] || $clf eval --table2 --seed $seed --trials 300 --config $c \
    --siamese-global $M/global-siamese.safetensors --siamese-local $M/local-siamese.safetensors \
    --siamese-fine $M/local-fine-siamese.safetensors --fine-crop 116 --fine-blend --threads 1 "$@" \
    --out $o --force > $o.log 2>&1
}
table $r/s8-night-realistic $r/refuse.toml 8 --shift realistic --lighting night &
table $r/s8-day-realistic $r/refuse.toml 8 --shift realistic --lighting day
wait
table $r/s8-day-realistic-off $r/off.toml 8 --shift realistic --lighting day &
table $r/s9-day $r/refuse.toml 9 --lighting day
wait
table $r/s9-night $r/refuse.toml 9 --lighting night
for t in s8-night-realistic s9-day s9-night; do
  scripts/compare-table2 $base/$t/table2.json $r/$t/table2.json | tee $r/$t-compare.md
done
scripts/compare-table2 $r/s8-day-realistic-off/table2.json $r/s8-day-realistic/table2.json | tee $r/s8-day-realistic-compare.md
echo PROBE29AZ DONE
