#!/usr/bin/env bash
# Probe 29ak (closed loop): global poses drawn on purpose low and beyond a cube. Probe 29aj
# found the shipped global network's seed-8 timeouts (trials 177 and 203, both lightings: the
# tool 3.2-3.7 cm above the table 12-16 cm beyond the goal cube as seen from the base, the arm
# stretched 0.80-0.82 m, the safety filter on every step) are states its half-sphere data
# rarely holds, and its on-policy visits (3 such timeouts in 900 rollouts) too few to teach
# them. `global.far_fraction` draws them on purpose: the tool 10-30 cm from the target cube,
# within 60 degrees of the direction from the base to the cube, 3-10 cm above the table top,
# tilted as the other poses (src/dataset/sampling.rs, draw_far_pose), from a stream of its own,
# so every other sample is the one the control drew.
# One arm against probe 29aj's control (the same draw, seed 31, 16 000 samples of the surface
# stage's global recipe, its fine-tune, calibration and tables, reused): the same draw with 30 %
# far poses, the shipped global Siamese network fine-tuned 1 epoch on it exactly as the
# control was (lr 3e-4, fp32, one thread), paired with the shipped local network, calibrated
# on seed 7.
#
# Rule, written before the arm ran (29aj's, against the same control): the far poses earn a
# full-recipe run only if, paired with the control on validation seed 8 unshifted (300 a
# lighting), the arm gains at least 3 trials net with fewer timeouts, and on validation seed 9
# under `realistic` (120 a lighting) loses at most 2 net with no more divergences and no more
# trials over a distractor. Otherwise the result is an ablation row.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} M=models/cpu r=runs/probe29ak d=data/probe29ak c=runs/probe29aj
mkdir -p $r $d
for f in pair-control/global-siamese.safetensors s8-control/table2.json s9-realistic-control/table2.json; do
  [[ -f $c/$f ]] || { echo "probe 29aj's control is missing $c/$f: run probe29aj-global-visits.sh first" >&2; exit 1; }
done
recipe=(--config configs/cpu.toml --view global --samples 16000 --seed 31 --set dataset.max_distractors=2
  --set 'dataset.shift="shadows=1,texture=0.3,specular=0.4"' --set dataset.shift_fraction=0.5)
[[ -f $d/far/.done ]] || { $clf gen-dataset "${recipe[@]}" --set global.far_fraction=0.3 --out $d/far && touch $d/far/.done; }
out=$r/global-far
[[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d/far --out $out \
  --init $M/global-siamese.safetensors --epochs 1 --siamese --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
  --set 'loss.value_target="v_eta"' --set augment.crop_fraction=0.95 --set 'train.precision="fp32"' \
  --set train.threads=1 > $out.log 2>&1 && touch $out/.done; }
p=$r/pair-far
mkdir -p $p
cp $M/local-siamese.safetensors $M/local-siamese.json $p/
cp $out/best.safetensors $p/global-siamese.safetensors
cp $out/best.json $p/global-siamese.json 2>/dev/null || true
[[ -f $p/local-siamese.thresholds.json ]] || $clf thresholds \
  --global $p/global-siamese.safetensors --local $p/local-siamese.safetensors > $r/thresholds-far.log 2>&1
for t in "s8 --seed 8 --trials 300" "s9-realistic --seed 9 --trials 120 --shift realistic"; do
  set -- $t; tag=$1; shift
  [[ -f $r/$tag-far/table2.json ]] || $clf eval --table2 "$@" --siamese-global $p/global-siamese.safetensors \
    --siamese-local $p/local-siamese.safetensors --out $r/$tag-far > $r/$tag-far.log 2>&1
done
echo PROBE29AK DONE
