#!/usr/bin/env bash
# Probe 29i (validation seed 5): does the surface stage need its second epoch? The distractor
# stage's Siamese networks (models/cpu at commit 3db7942) fine-tuned 1 epoch instead of 2 on
# the surface stage's datasets (data/probe29f), otherwise as probe 29f, against the shipped
# pair (2 epochs, f16).
set -euo pipefail
cd /work/main
clf=${CLF:-/tmp/clf/bin/clf} d=data/probe29f r=runs/probe29i from=runs/probe29h/d2
mkdir -p $r
for view in local global; do
  out=$r/$view-siamese; res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
  extra=(); [[ $view == global ]] && extra=(--set 'loss.value_target="v_eta"' --set augment.crop_fraction=0.95)
  [[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d/$view --out $out --siamese \
    --init $from/$view-siamese.safetensors --epochs 1 --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
    --set 'train.precision="fp32"' "${extra[@]}" "${res[@]}" && touch $out/.done; }
done
G=$r/global-siamese/best.safetensors L=$r/local-siamese/best.safetensors
for f in global local; do
  [[ -f $r/$f-siamese-f16.safetensors ]] || $clf export --checkpoint $r/$f-siamese/best.safetensors --out $r/$f-siamese-f16.safetensors --half
done
G=$r/global-siamese-f16.safetensors L=$r/local-siamese-f16.safetensors
[[ -f ${L%.safetensors}.thresholds.json ]] || $clf thresholds --global $G --local $L > $r/thresholds.log 2>&1
for spec in none distractors=2 realistic shadows=1 texture=0.5; do
  out=$r/eval-one-$(echo $spec | tr -d '=,.')
  [[ -f $out/table2.json ]] && continue
  $clf eval --table2 --seed 5 --trials 30 --siamese-global $G --siamese-local $L --shift $spec --out $out --force > $out.log 2>&1
done
echo PROBE29I DONE
