#!/usr/bin/env bash
# Probe (validation seed 5): training data with shadows, textures and highlights.
# Both networks fine-tuned 2 epochs from the shipped ones on 32 000 samples of the distractor
# stage's recipe (local seed 16, global seed 17), half of them through the surface families at
# the middle level of the sweep grid.
set -euo pipefail
cd /work/main
mkdir -p /tmp/clf/bin29f && cp target/release/clf target/release/clf-torch /tmp/clf/bin29f/
clf=/tmp/clf/bin29f/clf
SHIFT="shadows=0.75,texture=0.3,specular=0.4"
d=data/probe29f r=runs/probe29f
surf=(--set "dataset.shift=\"$SHIFT\"" --set dataset.shift_fraction=0.5 --set dataset.max_distractors=2)
for view in local global; do
  extra=(--seed 16 --set local.goal_fraction=0.3); [[ $view == global ]] && extra=(--seed 17)
  res=(); [[ -d $d/$view ]] && res=(--resume)
  [[ -f $d/$view/.done ]] || { $clf gen-dataset --config configs/cpu.toml --view $view --samples 32000 --out $d/$view "${surf[@]}" "${extra[@]}" "${res[@]}" && touch $d/$view/.done; }
done
for view in local global; do
  out=$r/$view-siamese; res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
  extra=(); [[ $view == global ]] && extra=(--set 'loss.value_target="v_eta"' --set augment.crop_fraction=0.95)
  [[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d/$view --out $out --siamese \
    --init models/cpu/$view-siamese.safetensors --epochs 2 --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
    --set 'train.precision="fp32"' "${extra[@]}" "${res[@]}" && touch $out/.done; }
done
G=$r/global-siamese/best.safetensors L=$r/local-siamese/best.safetensors
[[ -f ${L%.safetensors}.thresholds.json ]] || $clf thresholds --global $G --local $L > $r/thresholds.log 2>&1
for spec in shadows=1 texture=0.5 none realistic shadows=0.75 realistic,shadows=1,texture=0.3,specular=0.4; do
  for name in shipped surface; do
    g=$G l=$L; [[ $name == shipped ]] && g=models/cpu/global-siamese.safetensors l=models/cpu/local-siamese.safetensors
    out=$r/eval-$name-$(echo $spec | tr -d '=,.')
    [[ -f $out/table2.json ]] && continue
    $clf eval --table2 --seed 5 --trials 30 --siamese-global $g --siamese-local $l --shift $spec --out $out > $out.log 2>&1
  done
done
echo PROBE DONE
