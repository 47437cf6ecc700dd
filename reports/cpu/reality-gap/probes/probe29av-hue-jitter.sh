#!/usr/bin/env bash
# Probe 29av (validation seeds 8 and 9): probe 29au with the hue jitter narrowed. Probe 29au's
# hard-negative colours leave the hue jitter of the paper's augmentation (±0.1 of the colour
# circle, ±36°), which shows the cube at every hue from 327° to 39° and a night-lit purple
# (316°) at 280°–352°, so a network can tell them apart only by hue relative to the rest of
# the image. Here the same two fine-tunes on probe 29au's two sets (fresh for the shipped
# networks) with `augment.hue=0.02` (±7°, about what `white_balance=0.05` and the presets'
# tints move the cube's hue); everything else as in 29au, the shipped fine stage recalibrated.
#
# Rule, written before any cell ran (29au's): the pair goes into models/cpu (and the reported
# tables run once) only if, on validation seed 8 under `realistic` at night (300 trials,
# against the shipped pair run by the same binary), strictly fewer trials end over a
# distractor and no fewer are grasped, and on validation seed 9 unshifted (600 trials, against
# the shipped pair's table seed9-as-blend) it loses at most 3 trials net. Otherwise an
# ablation row.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} r=runs/probe29av d=data/probe29au
mkdir -p $r
for view in global local; do
  [[ -f $d/$view/.done ]] || { echo "probe 29au's $view set is missing: run probe29au-hue-negatives.sh"; exit 2; }
  out=$r/$view; res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
  extra=(); [[ $view == global ]] && extra=(--set 'loss.value_target="v_eta"' --set augment.crop_fraction=0.95)
  [[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d/$view --out $out --siamese \
    --init models/cpu/$view-siamese.safetensors --epochs 1 --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
    --set 'train.precision="fp32"' --set augment.hue=0.02 "${extra[@]}" "${res[@]}" && touch $out/.done; }
  [[ -f $r/$view-f16.safetensors ]] || $clf export --checkpoint $out/best.safetensors --out $r/$view-f16.safetensors --half
done
G=$r/global-f16.safetensors L=$r/local-f16.safetensors F=$r/fine-f16.safetensors
cp -n models/cpu/local-fine-siamese.safetensors $F; cp -n models/cpu/local-fine-siamese.json ${F%.safetensors}.json
printf '[views]\nlocal_crop = 116\n' > $r/fine-crop.toml
[[ -f $r/local-f16.thresholds.json ]] || $clf thresholds --global $G --local $L > $r/thresholds.log 2>&1
[[ -f $r/fine-f16.thresholds.json ]] || $clf thresholds --global $G --local $F --sim-config $r/fine-crop.toml > $r/thresholds-fine.log 2>&1
table() {  # out seed trials extra...
  local o=$1 seed=$2 n=$3; shift 3
  [[ -f $o/table2.json ]] || $clf eval --table2 --seed $seed --trials $n --siamese-global $G --siamese-local $L \
    --siamese-fine $F --fine-crop 116 --fine-blend --threads 1 "$@" --out $o --force > $o.log 2>&1
}
table $r/s8-night-realistic 8 300 --shift realistic --lighting night
scripts/compare-table2 runs/probe29au/s8-night-realistic-shipped/table2.json $r/s8-night-realistic/table2.json | tee $r/s8-compare.md
table $r/s9-day 9 300 --lighting day &
table $r/s9-night 9 300 --lighting night
wait
echo PROBE29AV DONE
