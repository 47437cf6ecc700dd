#!/usr/bin/env bash
# Probe 29ab (validation seeds 8 and 5): data dense in the last centimetre. On seed 8 most of the
# shipped pair's failed grasps are near misses: the pads overlap the cube by 2-14 mm of the 15 mm
# the grasp needs, the tool 1-2 cm off (probe 29w's runs). Goal-dense stages are what moved the
# local network before (ablations: S6Q, then S6QQ with local.goal_fraction=0.5: 560 -> 575 of
# 600, p = 0.006); the later stages drew 30 % of their poses near a grasp frame with offsets
# N(0, 2 cm) on each axis. Here half of them are drawn near one, with offsets N(0, 1 cm)
# (`local.goal_fraction=0.5`, `local.goal_sigma=0.01`; both set before any cell ran), on a fresh
# draw (seed 23) of the surface stage's local recipe otherwise (probe 29o's control set: shadows,
# textures and highlights on half the samples, up to two distractors). The shipped local Siamese
# network is fine-tuned 1 epoch on it exactly as probe 29o's control was (fp32, lr 3e-4),
# calibrated (`clf thresholds`, seed 7) and validated against that control, whose tables with
# the stalled-global rule are probe 29y's (runs/probe29y/seed8-control: 586 of 600;
# seed5-control-realistic: 115 of 120).
#
# Rule, written before any cell ran (29o's): the denser last centimetre goes into the recipe only
# if, against the control, (a) seed 8 unshifted (600 trials) gains grasps at McNemar p <= 0.1,
# and (b) seed 5 under `realistic` (120 trials) loses at most 2 trials net.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} d=data/probe29ab r=runs/probe29ab
mkdir -p $d $r
SHIFT="shadows=0.75,texture=0.3,specular=0.4"
surf=(--config configs/cpu.toml --view local --samples 32000 --seed 23 --set local.goal_fraction=0.5
  --set local.goal_sigma=0.01 --set "dataset.shift=\"$SHIFT\"" --set dataset.shift_fraction=0.5
  --set dataset.max_distractors=2)
res=(); [[ -d $d/lastcm ]] && res=(--resume)
[[ -f $d/lastcm/.done ]] || { $clf gen-dataset "${surf[@]}" --out $d/lastcm "${res[@]}" && touch $d/lastcm/.done; }
G=models/cpu/global-siamese.safetensors
out=$r/lastcm; res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
[[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d/lastcm --out $out --siamese \
  --init models/cpu/local-siamese.safetensors --epochs 1 --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
  --set 'train.precision="fp32"' "${res[@]}" && touch $out/.done; }
L=$r/lastcm-f16.safetensors
[[ -f $L ]] || $clf export --checkpoint $out/best.safetensors --out $L --half
[[ -f ${L%.safetensors}.thresholds.json ]] || $clf thresholds --global $G --local $L > $r/lastcm-thresholds.log 2>&1
o=$r/seed8-lastcm; [[ -f $o/table2.json ]] || $clf eval --table2 --seed 8 --trials 300 --siamese-global $G \
  --siamese-local $L --thresholds ${L%.safetensors}.thresholds.json --out $o --force > $o.log 2>&1
o=$r/seed5-lastcm-realistic; [[ -f $o/table2.json ]] || $clf eval --table2 --seed 5 --trials 60 --siamese-global $G \
  --siamese-local $L --thresholds ${L%.safetensors}.thresholds.json --shift realistic --out $o --force > $o.log 2>&1
for s in seed8 seed5; do
  a=runs/probe29y/$s-control; b=$r/$s-lastcm
  [[ $s == seed5 ]] && { a=$a-realistic; b=$b-realistic; }
  scripts/compare-table2 $a/table2.json $b/table2.json
done
echo PROBE29AB DONE
