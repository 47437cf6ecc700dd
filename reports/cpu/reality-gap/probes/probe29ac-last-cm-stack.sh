#!/usr/bin/env bash
# Probe 29ac (validation seeds 8 and 5): a second last-centimetre stage. Probe 29ab's one epoch
# on a set with half its poses near a grasp frame at N(0, 1 cm) moved the closed loop the
# intended way by a little (seed 8: 588 against its control's 586, p = 0.73; failed grasps 10
# -> 8). Goal-dense stages stacked is how S6QQ moved before (S6Q -> S6QQ: 560 -> 575 of 600).
# Here 29ab's network gets one more epoch on a fresh draw of its recipe (seed 24): `stack`.
# Its control is 29o's control network given one more epoch on a fresh draw of the control's
# own recipe (seed 25: 30 % of the poses near a grasp frame at 2 cm): `more`, the same
# amount of training without the denser last centimetre.
#
# Rule, written before any cell ran: a second last-centimetre stage goes into the recipe only
# if `stack` against `more` gains on seed 8 unshifted (600 trials) at McNemar p <= 0.1 and
# loses at most 2 trials net on seed 5 under `realistic` (120). `more` is trained and run
# only if `stack` already gains against 29o's control (586 of 600) at p <= 0.1 on seed 8;
# otherwise the rule has failed and the result is an ablation row.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} r=runs/probe29ac
mkdir -p $r
SHIFT="shadows=0.75,texture=0.3,specular=0.4"
G=models/cpu/global-siamese.safetensors
arm() {  # name, data seed, init checkpoint, extra gen-dataset settings...
  local name=$1 seed=$2 init=$3; shift 3
  local d=data/probe29ac/$name out=$r/$name res=()
  [[ -d $d ]] && res=(--resume)
  [[ -f $d/.done ]] || { $clf gen-dataset --config configs/cpu.toml --view local --samples 32000 --seed $seed \
    --set "dataset.shift=\"$SHIFT\"" --set dataset.shift_fraction=0.5 --set dataset.max_distractors=2 "$@" \
    --out $d "${res[@]}" && touch $d/.done; }
  res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
  [[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d --out $out --siamese \
    --init $init --epochs 1 --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
    --set 'train.precision="fp32"' "${res[@]}" && touch $out/.done; }
  local L=$r/$name-f16.safetensors
  [[ -f $L ]] || $clf export --checkpoint $out/best.safetensors --out $L --half
  [[ -f ${L%.safetensors}.thresholds.json ]] || $clf thresholds --global $G --local $L > $r/$name-thresholds.log 2>&1
  local o=$r/seed8-$name
  [[ -f $o/table2.json ]] || $clf eval --table2 --seed 8 --trials 300 --siamese-global $G \
    --siamese-local $L --thresholds ${L%.safetensors}.thresholds.json --out $o --force > $o.log 2>&1
  o=$r/seed5-$name-realistic
  [[ -f $o/table2.json ]] || $clf eval --table2 --seed 5 --trials 60 --siamese-global $G \
    --siamese-local $L --thresholds ${L%.safetensors}.thresholds.json --shift realistic --out $o --force > $o.log 2>&1
}
arm stack 24 runs/probe29ab/lastcm/best.safetensors --set local.goal_fraction=0.5 --set local.goal_sigma=0.01
scripts/compare-table2 runs/probe29y/seed8-control/table2.json $r/seed8-stack/table2.json | tee $r/stack-vs-c0.md
p=$(awk -F'|' '/Siam\./ {gsub(/ /,"",$7); print $7}' $r/stack-vs-c0.md)
gained=$(awk -F'|' '/Siam\./ {print $6-$5}' $r/stack-vs-c0.md)
if awk -v p="$p" -v g="$gained" 'BEGIN {exit !(p <= 0.1 && g > 0)}'; then
  arm more 25 runs/probe29o/control/best.safetensors --set local.goal_fraction=0.3
  for s in seed8 seed5; do
    a=$r/$s-more b=$r/$s-stack
    [[ $s == seed5 ]] && { a=$a-realistic; b=$b-realistic; }
    scripts/compare-table2 $a/table2.json $b/table2.json
  done
else
  echo "stack does not gain against 29o's control at p <= 0.1 (p = $p, net $gained): the rule has failed; more is not run"
  scripts/compare-table2 runs/probe29y/seed5-control-realistic/table2.json $r/seed5-stack-realistic/table2.json
fi
echo PROBE29AC DONE
