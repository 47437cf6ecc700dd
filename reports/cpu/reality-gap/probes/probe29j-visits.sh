#!/usr/bin/env bash
# Probe 29j (validation seeds 8 and 5): on-policy data for the local network. The states the
# shipped Siamese pair visits in the trials it fails (Table II of rollout seeds 41 and 42, and
# 43 under distractors=2, which no table reports or tunes on: `failures/` under runs/dagger)
# become 30 % (probe 29k: 10 %) of the poses of a local set of the surface stage's recipe
# (`dataset.visits`, every 3rd step under the local network), labelled by eq. (5) in their
# own scene. The shipped local Siamese network
# is fine-tuned 1 epoch on it, and, as the control, 1 epoch on the same recipe without the
# visits (the same seed: the samples that are not visits are the same); the shipped global
# network stays. Each pair is calibrated (`clf thresholds`, seed 7) and validated.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} d=data/probe29j r=runs/probe29j
mkdir -p $d $r runs/dagger
# The rollouts (the shipped pair; only the failing trials' traces are kept, under failures/).
for s in 41 42 43; do
  sh=(); [[ $s == 43 ]] && sh=(--shift distractors=2)
  out=runs/dagger/roll-$s; [[ -f $out/table2.json ]] || $clf eval --table2 --seed $s --trials 300 \
    --siamese-global models/cpu/global-siamese.safetensors --siamese-local models/cpu/local-siamese.safetensors \
    --thresholds models/cpu/local-siamese.thresholds.json "${sh[@]}" --out $out --force > $out.log 2>&1
done
SHIFT="shadows=0.75,texture=0.3,specular=0.4"
surf=(--config configs/cpu.toml --view local --samples 32000 --seed 21 --set local.goal_fraction=0.3
  --set "dataset.shift=\"$SHIFT\"" --set dataset.shift_fraction=0.5 --set dataset.max_distractors=2)
visits=(--set 'dataset.visits="runs/dagger"' --set dataset.visit_every=3)
# NAMES: `visits` (30 % of the poses), `control` (none); probe 29k: `visits10` (10 %).
names=${NAMES:-visits control}
for name in $names; do
  extra=()
  case $name in
    visits) extra=("${visits[@]}" --set dataset.visit_fraction=0.3) ;;
    visits10) extra=("${visits[@]}" --set dataset.visit_fraction=0.1) ;;
  esac
  res=(); [[ -d $d/$name ]] && res=(--resume)
  [[ -f $d/$name/.done ]] || { $clf gen-dataset "${surf[@]}" "${extra[@]}" --out $d/$name "${res[@]}" && touch $d/$name/.done; }
done
G=models/cpu/global-siamese.safetensors
for name in $names; do
  out=$r/$name; res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
  [[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d/$name --out $out --siamese \
    --init models/cpu/local-siamese.safetensors --epochs 1 --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
    --set 'train.precision="fp32"' "${res[@]}" && touch $out/.done; }
  L=$r/$name-f16.safetensors
  [[ -f $L ]] || $clf export --checkpoint $out/best.safetensors --out $L --half
  [[ -f ${L%.safetensors}.thresholds.json ]] || $clf thresholds --global $G --local $L > $r/$name-thresholds.log 2>&1
done
for name in $names; do
  L=$r/$name-f16.safetensors
  out=$r/seed8-$name; [[ -f $out/table2.json ]] || $clf eval --table2 --seed 8 --trials 300 --siamese-global $G \
    --siamese-local $L --thresholds ${L%.safetensors}.thresholds.json --out $out --force > $out.log 2>&1
done
for name in $names; do
  L=$r/$name-f16.safetensors
  out=$r/seed5-$name-realistic; [[ -f $out/table2.json ]] || $clf eval --table2 --seed 5 --trials 60 --siamese-global $G \
    --siamese-local $L --thresholds ${L%.safetensors}.thresholds.json --shift realistic --out $out --force > $out.log 2>&1
done
echo PROBE29J DONE
