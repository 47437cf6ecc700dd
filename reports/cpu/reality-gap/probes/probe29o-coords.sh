#!/usr/bin/env bash
# Probe 29o (validation seeds 8 and 5): coordinate channels in the local network's input
# (CoordConv, Liu et al. 2018). The shipped pair's non-grasps on seed 8 come to rest at table
# level 3-9 cm beside the goal cube, where the local V-hat sits at its floor at the goal
# (0.012-0.02 against a true V_eta of 0.04-0.12): the network does not resolve where the cube
# lies in its view relative to the tool at the view's centre, which a network that pools its
# features over the whole map knows only through padding. `model.coord_channels = true` gives
# the first convolution two more input channels, the pixel's x and y in [-1, 1]; --init from a
# checkpoint without them starts them at zero weight, so the fine-tune starts from the shipped
# network's function. The shipped local Siamese network is fine-tuned 1 epoch (fp32, lr 3e-4)
# on the surface stage's local recipe (seed 21, 32 000 samples, probe 29j's control set), with
# the channels (`coords`) and without (`control`); the shipped global network stays. Each pair
# is calibrated (`clf thresholds`, seed 7) and validated.
#
# Rule, written before any cell ran: coordinate channels go into the recipe only if, against
# the control, (a) seed 8 unshifted (600 trials) gains grasps at McNemar p <= 0.1, and (b) seed 5
# under `realistic` (120 trials) loses at most 2 trials net.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} d=data/probe29j r=runs/probe29o
mkdir -p $d $r
SHIFT="shadows=0.75,texture=0.3,specular=0.4"
surf=(--config configs/cpu.toml --view local --samples 32000 --seed 21 --set local.goal_fraction=0.3
  --set "dataset.shift=\"$SHIFT\"" --set dataset.shift_fraction=0.5 --set dataset.max_distractors=2)
res=(); [[ -d $d/control ]] && res=(--resume)
[[ -f $d/control/.done ]] || { $clf gen-dataset "${surf[@]}" --out $d/control "${res[@]}" && touch $d/control/.done; }
G=models/cpu/global-siamese.safetensors
names=${NAMES:-control coords}
for name in $names; do
  extra=(); [[ $name == coords ]] && extra=(--set model.coord_channels=true)
  out=$r/$name; res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
  [[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d/control --out $out --siamese \
    --init models/cpu/local-siamese.safetensors --epochs 1 --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
    --set 'train.precision="fp32"' "${extra[@]}" "${res[@]}" && touch $out/.done; }
  L=$r/$name-f16.safetensors
  [[ -f $L ]] || $clf export --checkpoint $out/best.safetensors --out $L --half
  [[ -f ${L%.safetensors}.thresholds.json ]] || $clf thresholds --global $G --local $L > $r/$name-thresholds.log 2>&1
done
for name in $names; do
  L=$r/$name-f16.safetensors
  out=$r/seed8-$name; [[ -f $out/table2.json ]] || $clf eval --table2 --seed 8 --trials 300 --siamese-global $G \
    --siamese-local $L --thresholds ${L%.safetensors}.thresholds.json --out $out --force > $out.log 2>&1
done
for name in $names; do
  L=$r/$name-f16.safetensors
  out=$r/seed5-$name-realistic; [[ -f $out/table2.json ]] || $clf eval --table2 --seed 5 --trials 60 --siamese-global $G \
    --siamese-local $L --thresholds ${L%.safetensors}.thresholds.json --shift realistic --out $out --force > $out.log 2>&1
done
echo PROBE29O DONE
