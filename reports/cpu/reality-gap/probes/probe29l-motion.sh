#!/usr/bin/env bash
# Probe 29l (validation seeds 8 and 5): training data that carries the loop's latency. Half of
# the poses of a local set of the surface stage's recipe draw the arm where the loop's command
# at θ had it τ ago (`dataset.motion_s = 0.09`, τ uniform in [0, 0.09 s]: the `realistic`
# preset's 60 ms frame age plus its 30 ms arm lag; `dataset.motion_fraction = 0.5`), while the
# crop and the labels take θ. The shipped local Siamese network is fine-tuned 1 epoch on it
# (fp32, lr 3e-4), as probe 29j's control was on the same recipe without it (same seed 21, so
# the samples outside the fraction are the control's byte for byte); the shipped global network
# stays; the pair is calibrated (`clf thresholds`, seed 7).
#
# Rule, written before any cell ran: adopt (fold into the surface stage) only if, against the
# control, (a) on seed 5 under `realistic` (120 trials) and seed 8 at night under
# `latency_ms=60,lag_ms=30` (60 trials), pooled, it grasps more with McNemar p <= 0.1 on the
# discordant trials, and (b) unshifted on seed 8 (600 trials) it loses at most 3 more trials
# than it gains. Otherwise not.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} d=data/probe29l r=runs/probe29l c=runs/probe29j
mkdir -p $d $r
SHIFT="shadows=0.75,texture=0.3,specular=0.4"
surf=(--config configs/cpu.toml --view local --samples 32000 --seed 21 --set local.goal_fraction=0.3
  --set "dataset.shift=\"$SHIFT\"" --set dataset.shift_fraction=0.5 --set dataset.max_distractors=2)
motion=(--set dataset.motion_s=0.09 --set dataset.motion_fraction=0.5)
res=(); [[ -d $d/motion ]] && res=(--resume)
[[ -f $d/motion/.done ]] || { $clf gen-dataset "${surf[@]}" "${motion[@]}" --out $d/motion "${res[@]}" && touch $d/motion/.done; }
G=models/cpu/global-siamese.safetensors
out=$r/motion; res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
[[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d/motion --out $out --siamese \
  --init models/cpu/local-siamese.safetensors --epochs 1 --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
  --set 'train.precision="fp32"' "${res[@]}" && touch $out/.done; }
L=$r/motion-f16.safetensors
[[ -f $L ]] || $clf export --checkpoint $out/best.safetensors --out $L --half
[[ -f ${L%.safetensors}.thresholds.json ]] || $clf thresholds --global $G --local $L > $r/motion-thresholds.log 2>&1
# The cells: the new network, and the control where probe 29j did not run the same cell.
for name in motion control; do
  L=$r/motion-f16.safetensors; [[ $name == control ]] && L=$c/control-f16.safetensors
  out=$r/seed8-night-latency-lag-$name; [[ -f $out/table2.json ]] || $clf eval --table2 --seed 8 --lighting night \
    --trials 60 --siamese-global $G --siamese-local $L --thresholds ${L%.safetensors}.thresholds.json \
    --shift latency_ms=60,lag_ms=30 --out $out --force > $out.log 2>&1
done
L=$r/motion-f16.safetensors
out=$r/seed5-motion-realistic; [[ -f $out/table2.json ]] || $clf eval --table2 --seed 5 --trials 60 --siamese-global $G \
  --siamese-local $L --thresholds ${L%.safetensors}.thresholds.json --shift realistic --out $out --force > $out.log 2>&1
out=$r/seed8-motion; [[ -f $out/table2.json ]] || $clf eval --table2 --seed 8 --trials 300 --siamese-global $G \
  --siamese-local $L --thresholds ${L%.safetensors}.thresholds.json --out $out --force > $out.log 2>&1
echo PROBE29L DONE
