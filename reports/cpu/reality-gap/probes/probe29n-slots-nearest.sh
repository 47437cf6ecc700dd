#!/usr/bin/env bash
# Probe 29n (validation seeds 8 and 5): probe 29m with the other multiple-choice loss,
# `loss.slot_loss = "nearest_floor"`. In 29m each sample's error was the mean of the nearest
# hypothesis's and the selected one's, so the selected hypothesis learned from both cubes'
# labels and settled between them (seed 8: 10 stops between two cubes against the control's
# 8). Here each hypothesis's error counts only where it is the nearest, and the selected one
# is held only from undercutting the label's V. Everything else as 29m (1 epoch from the
# shipped local Siamese network on probe 29j's control set, fp32, lr 3e-4, FC3 repeated into
# two hypotheses; the shipped global network; `clf thresholds`, seed 7).
#
# Rule, written before any cell ran: adopt (fold into the recipe) only if, against the
# control, (a) pooled over seed 8 unshifted (600 trials) and seed 5 under `realistic` (120
# trials) it grasps more with McNemar p <= 0.1 on the discordant trials, and (b) in neither
# cell it loses more trials than it gains. Otherwise not. Reported beside it: the stops
# between two cubes (Table II's placement) of both networks on seed 8.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} d=data/probe29j/control r=runs/probe29n c=runs/probe29j
mkdir -p $r
G=models/cpu/global-siamese.safetensors
out=$r/slots; res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
[[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d --out $out --siamese \
  --init models/cpu/local-siamese.safetensors --epochs 1 --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
  --set 'train.precision="fp32"' --set model.slots=2 --set 'loss.slot_loss="nearest_floor"' "${res[@]}" && touch $out/.done; }
L=$r/slots-f16.safetensors
[[ -f $L ]] || $clf export --checkpoint $out/best.safetensors --out $L --half
[[ -f ${L%.safetensors}.thresholds.json ]] || $clf thresholds --global $G --local $L > $r/slots-thresholds.log 2>&1
out=$r/seed8-slots; [[ -f $out/table2.json ]] || $clf eval --table2 --seed 8 --trials 300 --siamese-global $G \
  --siamese-local $L --thresholds ${L%.safetensors}.thresholds.json --out $out --force > $out.log 2>&1
out=$r/seed5-slots-realistic; [[ -f $out/table2.json ]] || $clf eval --table2 --seed 5 --trials 60 --siamese-global $G \
  --siamese-local $L --thresholds ${L%.safetensors}.thresholds.json --shift realistic --out $out --force > $out.log 2>&1
echo PROBE29N DONE
