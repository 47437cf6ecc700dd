#!/usr/bin/env bash
# Probe 29ar (validation seed 8): probe 29aq's 116 px fine stage, its goal poses drawn twice as
# wide. The 116 px stage removed every stop between two cubes of seed 8 (8 of 17 on seed 9) and
# still lost 5 (4) trials resting 3.1-3.8 cm off the grasp frame along the camera's line of
# sight, which the shipped network reads right. Its draw, the shipped last stage's recipe, puts
# half the poses at the goal with offsets N(0, 1 cm) a side, so poses 3-4 cm off are 3-4 sigma
# out and few; the fine network is never taught what 3 cm off in depth looks like at its
# magnification. Here the same recipe with `local.goal_sigma=0.02` (the default of every stage
# before the last, so 3-4 cm is 1.5-2 sigma), a fresh draw (seed 39, 16 000), otherwise 29aq's
# steps (2 epochs from the shipped local Siamese network, calibrated on seed 7 as a 116 px fine
# stage). The spread is the recipe's own earlier value, chosen before any arm ran with it.
#
# Rule, written before any arm ran (29ap's and 29aq's): the fine stage goes on to a confirmation
# on seed 9 only if, paired with the shipped pair's tables of this session's binaries, (a) seed 8
# unshifted (600; control runs/probe29ai/s8-calibrated, 592) gains at McNemar p <= 0.1 with
# fewer stops between two cubes, and (b) seed 8 under `realistic` (600; control
# runs/probe29al-s8-realistic-shipped, 575) loses at most 2 net with no divergence and no more
# trials over a distractor. Otherwise an ablation row.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} d=data/probe29ar r=runs/probe29ar p=reports/cpu/reality-gap/probes
mkdir -p $d $r
G=models/cpu/global-siamese.safetensors L=models/cpu/local-siamese.safetensors
SURF="shadows=0.75,texture=0.3,specular=0.4"
[[ -f $d/fine116/.done ]] || { $clf gen-dataset --config configs/cpu.toml --view local --samples 16000 \
  --seed 39 --set local.goal_fraction=0.5 --set local.goal_sigma=0.02 --set dataset.shift_fraction=0.5 \
  --set dataset.max_distractors=2 --set "dataset.shift=\"$SURF\"" --set views.local_crop=116 \
  --out $d/fine116 && touch $d/fine116/.done; }
out=$r/fine116; res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
[[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d/fine116 --out $out --siamese \
  --init $L --epochs 2 --set train.lr=3e-4 --set train.warmup_epochs=0.1 --set 'train.precision="fp32"' \
  "${res[@]}" > $out.log 2>&1 && touch $out/.done; }
F=$r/fine116-f16.safetensors
[[ -f $F ]] || $clf export --checkpoint $out/best.safetensors --out $F --half
[[ -f ${F%.safetensors}.thresholds.json ]] || $clf thresholds --global $G --local $F \
  --sim-config $p/crop116.toml > $r/fine116-thresholds.log 2>&1
run() {
  local tag=$1; shift
  [[ -f $r/$tag/table2.json ]] || $clf eval --table2 --seed 8 --trials 300 "$@" --threads 1 \
    --siamese-global $G --siamese-local $L --siamese-fine $F --fine-crop 116 --out $r/$tag > $r/$tag.log 2>&1
}
run s8 & a=$!
run s8-realistic --shift realistic & b=$!
wait $a; wait $b
echo PROBE29AR DONE
