#!/usr/bin/env bash
# Probe 29aq (validation seed 8): probe 29ap's fine stage at a crop that keeps the fingers.
# Probe 29ap's 96 px fine stage removed most stops between two cubes on seeds 8 and 9 (all 4,
# 10 of 17) by seeing the near cube finer, and lost as many trials resting ~3 cm off along the
# camera's line of sight: its crop cuts off the fingers (at the grasp they lie 43-58 raw px
# either side of the tool's projection, at seed 8's day-75 rest pose in the 130 px view),
# the reference that puts the cube between the pads in depth. 116 px (+-58) keeps them whole
# at that pose and still gives the last centimetres 1.12x the pixels of the 130 px crop. The
# size comes from that geometry, chosen before any arm ran with it. The same recipe as 29ap
# otherwise: a fresh draw (seed 37, 16 000) of the shipped local network's last-stage recipe at
# views.local_crop=116, the shipped local Siamese network fine-tuned 2 epochs on it (fp32, lr
# 3e-4), calibrated as a fine stage on seed 7 (`clf thresholds --sim-config crop116.toml`),
# below the shipped pair (`--siamese-fine F --fine-crop 116`).
#
# Rule, written before any arm ran (29ap's): the fine stage goes on to a confirmation on seed 9
# only if, paired with the shipped pair's tables of this session's binaries, (a) seed 8
# unshifted (600; control runs/probe29ai/s8-calibrated, 592) gains at McNemar p <= 0.1 with
# fewer stops between two cubes, and (b) seed 8 under `realistic` (600; control
# runs/probe29al-s8-realistic-shipped, 575) loses at most 2 net with no divergence and no more
# trials over a distractor. Otherwise an ablation row.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} d=data/probe29aq r=runs/probe29aq p=reports/cpu/reality-gap/probes
mkdir -p $d $r
G=models/cpu/global-siamese.safetensors L=models/cpu/local-siamese.safetensors
SURF="shadows=0.75,texture=0.3,specular=0.4"
[[ -f $d/fine116/.done ]] || { $clf gen-dataset --config configs/cpu.toml --view local --samples 16000 \
  --seed 37 --set local.goal_fraction=0.5 --set local.goal_sigma=0.01 --set dataset.shift_fraction=0.5 \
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
echo PROBE29AQ DONE
