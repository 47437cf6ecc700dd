#!/usr/bin/env bash
# Probe 29q (validation seeds 8 and 5): close pairs along the camera's depth axis in the local
# data. 18 of the shipped pairs' 23 non-grasps under the local network on seed 8 stop at table
# level 2-5 cm behind the target, with a second cube 6-21 cm further behind along the camera's
# line of sight (README "Where the local network stops"). Here half the multi-cube scenes of
# probe 29j's control recipe (the surface stage's local recipe, seed 21, 32 000 samples) have
# their second cube moved 6-16 cm from the first (`dataset.close_pair_fraction = 0.5`, the
# default `close_pair_radius`), along the camera's depth axis within +-30 degrees
# (`dataset.close_pair_depth_deg = 30`, either way). The shipped local Siamese network is
# fine-tuned 1 epoch on it (fp32, lr 3e-4) and compared with probe 29o's control (the same
# recipe without the pairs, trained on this machine); the shipped global network stays.
#
# Rule, written before any cell ran: depth pairs go into the recipe only if, against 29o's
# control, (a) seed 8 unshifted (600 trials) gains grasps at McNemar p <= 0.1, and (b) seed 5
# under `realistic` (120 trials) loses at most 2 trials net.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} d=data/probe29q r=runs/probe29q
mkdir -p $d $r
SHIFT="shadows=0.75,texture=0.3,specular=0.4"
surf=(--config configs/cpu.toml --view local --samples 32000 --seed 21 --set local.goal_fraction=0.3
  --set "dataset.shift=\"$SHIFT\"" --set dataset.shift_fraction=0.5 --set dataset.max_distractors=2)
pairs=(--set dataset.close_pair_fraction=0.5 --set dataset.close_pair_depth_deg=30)
res=(); [[ -d $d/depth ]] && res=(--resume)
[[ -f $d/depth/.done ]] || { $clf gen-dataset "${surf[@]}" "${pairs[@]}" --out $d/depth "${res[@]}" && touch $d/depth/.done; }
G=models/cpu/global-siamese.safetensors
out=$r/depth; res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
[[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d/depth --out $out --siamese \
  --init models/cpu/local-siamese.safetensors --epochs 1 --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
  --set 'train.precision="fp32"' "${res[@]}" && touch $out/.done; }
L=$r/depth-f16.safetensors
[[ -f $L ]] || $clf export --checkpoint $out/best.safetensors --out $L --half
[[ -f ${L%.safetensors}.thresholds.json ]] || $clf thresholds --global $G --local $L > $r/depth-thresholds.log 2>&1
o=$r/seed8-depth; [[ -f $o/table2.json ]] || $clf eval --table2 --seed 8 --trials 300 --siamese-global $G \
  --siamese-local $L --thresholds ${L%.safetensors}.thresholds.json --out $o --force > $o.log 2>&1
o=$r/seed5-depth-realistic; [[ -f $o/table2.json ]] || $clf eval --table2 --seed 5 --trials 60 --siamese-global $G \
  --siamese-local $L --thresholds ${L%.safetensors}.thresholds.json --shift realistic --out $o --force > $o.log 2>&1
echo PROBE29Q DONE
