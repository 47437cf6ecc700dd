#!/usr/bin/env bash
# Probe 29an (validation seed 8): local data drawn through a camera off its calibration at the
# `realistic` preset's own levels. The two seed-8 night trials that end over a distractor under
# `realistic` (125, 131) need the preset's camera geometry (probe29am-replays.sh: without it
# both end 3-4 cm from the goal cube, without any other group still at the distractor). Probe
# 29e drew half a set through large geometry errors (the sweep's middle levels) and lost
# `realistic`; its "what would follow" was the mild levels a calibrated set-up meets, untried.
# Here: a fresh draw (seed 33, 16 000 samples) of the shipped local recipe's last stage (the
# last-centimetre set: 50 % goal poses at N(0, 1 cm), half the samples with shadows, textures
# and highlights, up to two distractors) twice: the control as the recipe draws it, the
# treatment with its shifted half also through the preset's camera geometry (camera_mm=5,
# camera_deg=0.5, focal_pct=1, principal_px=4, distortion_k1=-0.05; the crop placed through the
# calibrated camera, as the loop places it). Each fine-tunes the shipped local Siamese network
# 1 epoch (fp32, lr 3e-4, one thread each, side by side), with the shipped global network,
# calibrated on seed 7.
#
# Rule, written before any arm ran: the geometry data earns a full-recipe run (a later session)
# only if, against the control, (a) on seed 8 under `realistic` (300 a lighting) it gains at
# McNemar p <= 0.1 with no more trials over a distractor, and (b) on seed 8 unshifted it loses
# at most 2 trials net. Otherwise an ablation row.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} d=data/probe29an r=runs/probe29an G=models/cpu/global-siamese.safetensors
mkdir -p $d $r
SURF="shadows=0.75,texture=0.3,specular=0.4"
GEO="camera_mm=5,camera_deg=0.5,focal_pct=1,principal_px=4,distortion_k1=-0.05"
recipe=(--config configs/cpu.toml --view local --samples 16000 --seed 33 --set local.goal_fraction=0.5
  --set local.goal_sigma=0.01 --set dataset.shift_fraction=0.5 --set dataset.max_distractors=2)
draw() {
  local name=$1 shift=$2
  [[ -f $d/$name/.done ]] || { $clf gen-dataset "${recipe[@]}" --set "dataset.shift=\"$shift\"" \
    --out $d/$name && touch $d/$name/.done; }
}
draw control "$SURF"; draw geometry "$SURF,$GEO"
tune() {
  local name=$1 out=$r/$1
  [[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d/$name --out $out --siamese \
    --init models/cpu/local-siamese.safetensors --epochs 1 --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
    --set 'train.precision="fp32"' --set train.threads=1 > $out.log 2>&1 && touch $out/.done; }
}
tune control & a=$!; tune geometry & b=$!; wait $a; wait $b
for name in control geometry; do
  L=$r/$name-f16.safetensors
  [[ -f $L ]] || $clf export --checkpoint $r/$name/best.safetensors --out $L --half
  [[ -f ${L%.safetensors}.thresholds.json ]] || $clf thresholds --global $G --local $L > $r/$name-thresholds.log 2>&1
  for t in "s8-realistic --shift realistic" "s8 --shift none"; do
    set -- $t; tag=$1; shift
    o=$r/$tag-$name
    [[ -f $o/table2.json ]] || $clf eval --table2 --seed 8 --trials 300 "$@" --siamese-global $G \
      --siamese-local $L --thresholds ${L%.safetensors}.thresholds.json --out $o > $o.log 2>&1
  done
done
echo PROBE29AN DONE
