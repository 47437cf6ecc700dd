#!/usr/bin/env bash
# Probe 29aj (closed loop): on-policy data for the global network. 4 of the shipped pair's 8
# non-grasps on validation seed 8 are timeouts (trials 177 and 203, both lightings; the vanilla
# pair's too): the global network brings the tool to the table 12-16 cm from the cube with the
# arm near its reach, pushes into the table, and the safety filter leaves it crawling (probes
# README, "What the shipped pair's other seed-8 failures are"). Those are states the global
# data (poses on half-spheres about a cube) rarely holds. As probe 29j did for the local
# network, the states the global network visits in failing rollouts become poses of its data
# (`dataset.visits`, labelled by eq. 5).
# Rollouts: Table II of seeds 51, 52, 53 (300 trials each, day only: the timeouts are the
# scene's, both lightings alike), the shipped pair; no table reports or tunes on them.
# Two arms, each the shipped global Siamese network fine-tuned 1 epoch (lr 3e-4, fp32, one
# thread each, side by side) on 16 000 samples of a fresh draw (seed 31) of the surface stage's
# global recipe: the control as drawn, the treatment with 30 % of its poses from the rollouts'
# global-driven visits. Each paired with the shipped local network, calibrated on seed 7.
#
# Rule, written before any arm ran: the visits earn a full-recipe run (the global chains with
# such a stage, a later session) only if, paired with the control on validation seed 8
# unshifted (300 a lighting), the treatment gains at least 3 trials net with fewer timeouts,
# and on validation seed 9 under `realistic` (120 a lighting) loses at most 2 net with no more
# divergences and no more trials over a distractor. Otherwise the result is an ablation row.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} M=models/cpu r=runs/probe29aj d=data/probe29aj
mkdir -p $r $d $r/rolls
for s in 51 52 53; do
  [[ -f $r/roll-$s/table2.json ]] || $clf eval --table2 --seed $s --trials 300 --lighting day \
    --siamese-global $M/global-siamese.safetensors --siamese-local $M/local-siamese.safetensors \
    --out $r/roll-$s > $r/roll-$s.log 2>&1
  rm -rf $r/rolls/$s; cp -r $r/roll-$s/failures $r/rolls/$s
done
recipe=(--config configs/cpu.toml --view global --samples 16000 --seed 31 --set dataset.max_distractors=2
  --set 'dataset.shift="shadows=1,texture=0.3,specular=0.4"' --set dataset.shift_fraction=0.5)
[[ -f $d/control/.done ]] || { $clf gen-dataset "${recipe[@]}" --out $d/control && touch $d/control/.done; }
[[ -f $d/visits/.done ]] || { $clf gen-dataset "${recipe[@]}" --set "dataset.visits=\"$r/rolls\"" \
  --set dataset.visit_fraction=0.3 --out $d/visits && touch $d/visits/.done; }
tune() {
  local name=$1 out=$r/global-$1
  [[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d/$name --out $out \
    --init $M/global-siamese.safetensors --epochs 1 --siamese --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
    --set 'loss.value_target="v_eta"' --set augment.crop_fraction=0.95 --set 'train.precision="fp32"' \
    --set train.threads=1 > $out.log 2>&1 && touch $out/.done; }
}
tune control & a=$!; tune visits & b=$!; wait $a; wait $b
for name in control visits; do
  mkdir -p $r/pair-$name
  cp $M/local-siamese.safetensors $M/local-siamese.json $r/pair-$name/
  cp $r/global-$name/best.safetensors $r/pair-$name/global-siamese.safetensors
  cp $r/global-$name/best.json $r/pair-$name/global-siamese.json 2>/dev/null || true
  [[ -f $r/pair-$name/local-siamese.thresholds.json ]] || $clf thresholds \
    --global $r/pair-$name/global-siamese.safetensors --local $r/pair-$name/local-siamese.safetensors > $r/thresholds-$name.log 2>&1
  for t in "s8 --seed 8 --trials 300" "s9-realistic --seed 9 --trials 120 --shift realistic"; do
    set -- $t; tag=$1; shift
    [[ -f $r/$tag-$name/table2.json ]] || $clf eval --table2 "$@" --siamese-global $r/pair-$name/global-siamese.safetensors \
      --siamese-local $r/pair-$name/local-siamese.safetensors --out $r/$tag-$name > $r/$tag-$name.log 2>&1
  done
done
echo PROBE29AJ DONE
