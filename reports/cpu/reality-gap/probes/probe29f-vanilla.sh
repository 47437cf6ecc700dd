#!/usr/bin/env bash
# The same surface stage for the vanilla pair (the shipping step's first part).
set -euo pipefail
cd /work/main
clf=/tmp/clf/bin29f/clf d=data/probe29f r=runs/probe29f
for view in local global; do
  out=$r/$view-vanilla; res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
  extra=(); [[ $view == global ]] && extra=(--set 'loss.value_target="v_eta"' --set augment.crop_fraction=0.95)
  [[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d/$view --out $out \
    --init models/cpu/$view-vanilla.safetensors --epochs 2 --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
    --set 'train.precision="fp32"' "${extra[@]}" "${res[@]}" && touch $out/.done; }
  target/release/clf export --checkpoint $out/best.safetensors --out models/candidates/surfaces/$view-vanilla.safetensors --half --force
done
target/release/clf thresholds --global models/candidates/surfaces/global-vanilla.safetensors --local models/candidates/surfaces/local-vanilla.safetensors > $r/thresholds-vanilla.log 2>&1
echo VANILLA DONE
