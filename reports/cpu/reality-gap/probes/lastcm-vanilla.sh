#!/usr/bin/env bash
# The shipped local vanilla network through the same two last-centimetre epochs as `stack`
# (probe 29ab's seed-23 set, then 29ac's seed-24 set), fp32, then f16 and its calibration.
set -euo pipefail
cd /work/main
clf=target/release/clf r=runs/lastcm
from=models/cpu/local-vanilla.safetensors
for stage in "lc1 data/probe29ab/lastcm" "lc2 data/probe29ac/stack"; do
  read -r name d <<< "$stage"
  out=$r/vanilla-$name res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
  [[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d --out $out \
    --init $from --epochs 1 --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
    --set 'train.precision="fp32"' "${res[@]}" && touch $out/.done; }
  from=$out/best.safetensors
done
L=$r/vanilla-f16.safetensors
[[ -f $L ]] || $clf export --checkpoint $from --out $L --half
[[ -f ${L%.safetensors}.thresholds.json ]] || $clf thresholds --global models/cpu/global-vanilla.safetensors --local $L > $r/vanilla-thresholds.log 2>&1
echo VANILLA DONE
