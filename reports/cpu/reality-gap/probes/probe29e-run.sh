#!/usr/bin/env bash
# Probe (validation seed 5): does local training data drawn through the image shifts help?
# Rebuilt 2026-12-21 after the 2026-12-18 run was lost with its machine.
set -euo pipefail
cd /work/main
clf=target/release/clf
SHIFT="camera_mm=20,camera_deg=2,focal_pct=5,principal_px=25,distortion_k1=-0.1,noise=10,jpeg=50,exposure=0.7,white_balance=0.1,light=60"
d=data/probe29e r=runs/probe29e
common=(--config configs/cpu.toml --view local --seed 15 --samples 32000 --set local.goal_fraction=0.3 --set dataset.max_distractors=2)
for name in control shift; do
  extra=(); [[ $name == shift ]] && extra=(--set "dataset.shift=\"$SHIFT\"" --set dataset.shift_fraction=0.5)
  res=(); [[ -d $d/$name ]] && res=(--resume)
  [[ -f $d/$name/.done ]] || { $clf gen-dataset "${common[@]}" --out $d/$name "${extra[@]}" "${res[@]}" && touch $d/$name/.done; }
done
for name in control shift; do
  out=$r/local-$name; res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
  [[ -f $out/best.safetensors || -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d/$name --out $out --siamese \
    --init models/cpu/local-siamese.safetensors --epochs 2 --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
    --set 'train.precision="fp32"' "${res[@]}" && touch $out/.done; }
done
G=models/cpu/global-siamese.safetensors
for name in control shift; do
  L=$r/local-$name/best.safetensors
  [[ -f ${L%.safetensors}.thresholds.json ]] || $clf thresholds --global $G --local $L > $r/thresholds-$name.log 2>&1
done
for spec in none realistic principal_px=50 focal_pct=10 camera_deg=4 light=90; do
  for name in shipped control shift; do
    L=$r/local-$name/best.safetensors; [[ $name == shipped ]] && L=models/cpu/local-siamese.safetensors
    out=$r/eval-$name-${spec//=/}
    [[ -f $out/table2.json ]] && continue
    $clf eval --table2 --seed 5 --trials 30 --siamese-global $G --siamese-local $L --shift $spec --out $out > $out.log 2>&1
  done
done
echo PROBE DONE
