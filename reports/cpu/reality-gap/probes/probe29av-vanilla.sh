#!/usr/bin/env bash
# Probe 29av's vanilla pair: the shipped vanilla networks through probe 29av's two fine-tunes
# (probe 29au's sets, one epoch, lr 3e-4, fp32, `augment.hue=0.02`), so that the two pairs stay
# one recipe apart in γ only, as every stage before; chosen with the Siamese pair and not
# validated apart. Trained beside the Siamese pair's seed-9 tables, used only if its rule holds.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} r=runs/probe29av/vanilla d=data/probe29au
mkdir -p $r
for view in global local; do
  out=$r/$view; res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
  extra=(); [[ $view == global ]] && extra=(--set 'loss.value_target="v_eta"' --set augment.crop_fraction=0.95)
  [[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d/$view --out $out \
    --init models/cpu/$view-vanilla.safetensors --epochs 1 --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
    --set 'train.precision="fp32"' --set augment.hue=0.02 "${extra[@]}" "${res[@]}" && touch $out/.done; }
  [[ -f $r/$view-f16.safetensors ]] || $clf export --checkpoint $out/best.safetensors --out $r/$view-f16.safetensors --half
done
G=$r/global-f16.safetensors L=$r/local-f16.safetensors F=$r/fine-f16.safetensors
cp -n models/cpu/local-fine-vanilla.safetensors $F; cp -n models/cpu/local-fine-vanilla.json ${F%.safetensors}.json
printf '[views]\nlocal_crop = 116\n' > $r/fine-crop.toml
[[ -f $r/local-f16.thresholds.json ]] || $clf thresholds --global $G --local $L > $r/thresholds.log 2>&1
[[ -f $r/fine-f16.thresholds.json ]] || $clf thresholds --global $G --local $F --sim-config $r/fine-crop.toml > $r/thresholds-fine.log 2>&1
echo PROBE29AV-VANILLA DONE
