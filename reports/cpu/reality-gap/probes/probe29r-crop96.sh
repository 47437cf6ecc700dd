#!/usr/bin/env bash
# Probe 29r (validation seeds 8 and 5): a tighter local crop, the same pixels on the last
# centimetres. At the shipped pair's seed-8 stops the tool is 2-5 cm behind the target along
# the camera's depth axis, at table level, the fingers either side of the cube in the image
# (trial 138: the fingertips' ends 10 raw px above the cube's base, the far cube 45 px above the
# tool, behind the palm). Depth along the line of sight shows in the image as that vertical
# offset only, ~2.5 raw px per cm, 3 px per cm in the 160 px view of the paper's 130 px crop.
# A 96 px crop drawn at the same 160 px gives it 1.35x the pixels (4.2 per cm) at the same
# network cost, and leaves a cube more than ~14 cm behind the tool out of view. Both the probe
# and its control fine-tune the shipped local Siamese network 2 epochs (fp32, lr 3e-4, one
# thread each, at once) on the surface stage's local recipe (seed 21, 32 000 samples): the
# control on probe 29j's set, the probe on the same draw with views.local_crop=96. Each pair
# (shipped global network) is calibrated (`clf thresholds`, seed 7, the probe with
# --sim-config crop96.toml) and validated with its own crop.
#
# Rule, written before any cell ran: the tighter crop goes into the recipe only if, against
# the control, (a) seed 8 unshifted (600 trials) gains grasps at McNemar p <= 0.1, and (b) seed 5
# under `realistic` (120 trials) loses at most 2 trials net.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} d=data/probe29r r=runs/probe29r p=reports/cpu/reality-gap/probes
mkdir -p $d $r
SHIFT="shadows=0.75,texture=0.3,specular=0.4"
surf=(--config configs/cpu.toml --view local --samples 32000 --seed 21 --set local.goal_fraction=0.3
  --set "dataset.shift=\"$SHIFT\"" --set dataset.shift_fraction=0.5 --set dataset.max_distractors=2)
res=(); [[ -d $d/crop96 ]] && res=(--resume)
[[ -f $d/crop96/.done ]] || { $clf gen-dataset "${surf[@]}" --set views.local_crop=96 --out $d/crop96 "${res[@]}" && touch $d/crop96/.done; }
G=models/cpu/global-siamese.safetensors
train() { # name data
  local out=$r/$1 res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
  [[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $2 --out $out --siamese \
    --init models/cpu/local-siamese.safetensors --epochs 2 --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
    --set 'train.precision="fp32"' --set train.threads=1 "${res[@]}" > $out.log 2>&1 && touch $out/.done; }
}
train control2 data/probe29j/control & a=$!
train crop96 $d/crop96 & b=$!
wait $a; wait $b
for name in control2 crop96; do
  sim=(); [[ $name == crop96 ]] && sim=(--sim-config $p/crop96.toml)
  L=$r/$name-f16.safetensors
  [[ -f $L ]] || $clf export --checkpoint $r/$name/best.safetensors --out $L --half
  [[ -f ${L%.safetensors}.thresholds.json ]] || $clf thresholds --global $G --local $L "${sim[@]}" > $r/$name-thresholds.log 2>&1
  out=$r/seed8-$name; [[ -f $out/table2.json ]] || $clf eval --table2 --seed 8 --trials 300 --siamese-global $G \
    --siamese-local $L --thresholds ${L%.safetensors}.thresholds.json "${sim[@]}" --out $out --force > $out.log 2>&1
  out=$r/seed5-$name-realistic; [[ -f $out/table2.json ]] || $clf eval --table2 --seed 5 --trials 60 --siamese-global $G \
    --siamese-local $L --thresholds ${L%.safetensors}.thresholds.json "${sim[@]}" --shift realistic --out $out --force > $out.log 2>&1
done
echo PROBE29R DONE
