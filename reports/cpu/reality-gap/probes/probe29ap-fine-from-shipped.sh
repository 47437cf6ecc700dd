#!/usr/bin/env bash
# Probe 29ap (validation seed 8): a fine local stage made from the shipped local network. What
# the shipped pair leaves unshifted is the stop between two cubes: the local network converges
# 3.6-5 cm from the nearer cube, 20-40 % of the way to a second one in its 130 px crop (seed 8's
# day 249, 271, 281, night 102; reported seed 2020's day 24 and 38). A 96 px crop leaves a cube
# more than ~14 cm behind the tool out of view and gives the last centimetres 1.35x the pixels:
# as the whole local network (C5) it lowered those stops (10 -> 4) but moved the hand-over; as a
# fine stage below the local one (C6f, probe 29v, made from an older recipe) it kept the
# hand-over and gained 589 against 585, short of its rule (p = 0.18). Not tried: a fine stage
# fine-tuned from the shipped local network (C12) on the shipped last stage's own recipe.
# Here: a fresh draw (seed 35, 16 000) of that recipe (50 % goal poses at N(0, 1 cm), surfaces
# on half, up to two distractors) with views.local_crop=96, the shipped local Siamese network
# fine-tuned 2 epochs on it (fp32, lr 3e-4), calibrated as a fine stage on seed 7
# (`clf thresholds --sim-config crop96.toml`), run below the shipped pair
# (`--siamese-fine F --fine-crop 96`).
#
# Rule, written before any arm ran: the fine stage goes on to a confirmation on seed 9 (then,
# if it holds there too, the shipped set-up) only if, paired with the shipped pair's tables of
# this session's binaries, (a) seed 8 unshifted (600; control runs/probe29ai/s8-calibrated,
# 592) gains at McNemar p <= 0.1 with fewer stops between two cubes, and (b) seed 8 under
# `realistic` (600; control runs/probe29al-s8-realistic-shipped, 575) loses at most 2 net with
# no divergence and no more trials over a distractor. Otherwise an ablation row.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} d=data/probe29ap r=runs/probe29ap p=reports/cpu/reality-gap/probes
mkdir -p $d $r
G=models/cpu/global-siamese.safetensors L=models/cpu/local-siamese.safetensors
SURF="shadows=0.75,texture=0.3,specular=0.4"
[[ -f $d/fine96/.done ]] || { $clf gen-dataset --config configs/cpu.toml --view local --samples 16000 \
  --seed 35 --set local.goal_fraction=0.5 --set local.goal_sigma=0.01 --set dataset.shift_fraction=0.5 \
  --set dataset.max_distractors=2 --set "dataset.shift=\"$SURF\"" --set views.local_crop=96 \
  --out $d/fine96 && touch $d/fine96/.done; }
out=$r/fine96; res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
[[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d/fine96 --out $out --siamese \
  --init $L --epochs 2 --set train.lr=3e-4 --set train.warmup_epochs=0.1 --set 'train.precision="fp32"' \
  "${res[@]}" > $out.log 2>&1 && touch $out/.done; }
F=$r/fine96-f16.safetensors
[[ -f $F ]] || $clf export --checkpoint $out/best.safetensors --out $F --half
[[ -f ${F%.safetensors}.thresholds.json ]] || $clf thresholds --global $G --local $F \
  --sim-config $p/crop96.toml > $r/fine96-thresholds.log 2>&1
run() {
  local tag=$1; shift
  [[ -f $r/$tag/table2.json ]] || $clf eval --table2 --seed 8 --trials 300 "$@" --threads 1 \
    --siamese-global $G --siamese-local $L --siamese-fine $F --fine-crop 96 --out $r/$tag > $r/$tag.log 2>&1
}
run s8 & a=$!
run s8-realistic --shift realistic & b=$!
wait $a; wait $b
echo PROBE29AP DONE
