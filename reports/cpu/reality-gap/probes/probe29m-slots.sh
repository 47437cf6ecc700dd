#!/usr/bin/env bash
# Probe 29m (validation seeds 8 and 5): two hypotheses in the local network's head
# (`model.slots = 2`, multiple-choice loss: src/net/loss.rs `multiple_choice_loss`), against
# the single head that averages two cubes' pulls where it cannot tell which is nearer
# (docs/ablations.md "What is left: two cubes in the local view"). The shipped local Siamese
# network is fine-tuned 1 epoch with FC3 repeated into two hypotheses, on probe 29j's control
# set (the surface stage's recipe, seed 21) with the control's settings (fp32, lr 3e-4), so
# the only difference from probe 29j's control network is the head; the shipped global
# network stays; the pair is calibrated (`clf thresholds`, seed 7).
#
# Rule, written before any cell ran: adopt (fold into the recipe) only if, against the
# control, (a) pooled over seed 8 unshifted (600 trials) and seed 5 under `realistic` (120
# trials) it grasps more with McNemar p <= 0.1 on the discordant trials, and (b) in neither
# cell it loses more trials than it gains. Otherwise not. Reported beside it: the stops
# between two cubes (Table II's placement) of both networks on seed 8.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} d=data/probe29j/control r=runs/probe29m c=runs/probe29j
mkdir -p $r
G=models/cpu/global-siamese.safetensors
out=$r/slots; res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
[[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d --out $out --siamese \
  --init models/cpu/local-siamese.safetensors --epochs 1 --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
  --set 'train.precision="fp32"' --set model.slots=2 "${res[@]}" && touch $out/.done; }
L=$r/slots-f16.safetensors
[[ -f $L ]] || $clf export --checkpoint $out/best.safetensors --out $L --half
[[ -f ${L%.safetensors}.thresholds.json ]] || $clf thresholds --global $G --local $L > $r/slots-thresholds.log 2>&1
out=$r/seed8-slots; [[ -f $out/table2.json ]] || $clf eval --table2 --seed 8 --trials 300 --siamese-global $G \
  --siamese-local $L --thresholds ${L%.safetensors}.thresholds.json --out $out --force > $out.log 2>&1
out=$r/seed5-slots-realistic; [[ -f $out/table2.json ]] || $clf eval --table2 --seed 5 --trials 60 --siamese-global $G \
  --siamese-local $L --thresholds ${L%.safetensors}.thresholds.json --shift realistic --out $out --force > $out.log 2>&1
echo PROBE29M DONE
