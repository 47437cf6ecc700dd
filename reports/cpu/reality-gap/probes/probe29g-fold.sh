#!/usr/bin/env bash
# Probe 29g (validation seed 5): can the distractor stage be folded into the surface stage?
# The Siamese networks from before the distractor stage (models/cpu at commit 6c0af38) are
# fine-tuned 2 epochs straight on the surface stage's datasets (data/probe29f: seeds 16 / 17,
# up to 2 distractors, half through shadows=0.75,texture=0.3,specular=0.4), exactly as probe
# 29f fine-tuned the distractor-stage networks, and compared with the shipped pair (T1).
set -euo pipefail
cd /work/main
clf=${CLF:-/tmp/clf/bin/clf} d=data/probe29f r=runs/probe29g from=runs/probe29g/from
for view in local global; do
  out=$r/$view-siamese; res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
  extra=(); [[ $view == global ]] && extra=(--set 'loss.value_target="v_eta"' --set augment.crop_fraction=0.95)
  [[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d/$view --out $out --siamese \
    --init $from/$view-siamese.safetensors --epochs 2 --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
    --set 'train.precision="fp32"' "${extra[@]}" "${res[@]}" && touch $out/.done; }
done
G=$r/global-siamese/best.safetensors L=$r/local-siamese/best.safetensors
[[ -f ${L%.safetensors}.thresholds.json ]] || $clf thresholds --global $G --local $L > $r/thresholds.log 2>&1
for spec in none distractors=2 realistic shadows=1 texture=0.5; do
  for name in folded shipped; do
    g=$G l=$L; [[ $name == shipped ]] && g=models/cpu/global-siamese.safetensors l=models/cpu/local-siamese.safetensors
    out=$r/eval-$name-$(echo $spec | tr -d '=,.')
    [[ -f $out/table2.json ]] && continue
    $clf eval --table2 --seed 5 --trials 30 --siamese-global $g --siamese-local $l --shift $spec --out $out --force > $out.log 2>&1
  done
done
echo PROBE DONE
