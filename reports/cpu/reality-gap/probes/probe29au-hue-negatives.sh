#!/usr/bin/env bash
# Probe 29au (validation seeds 8 and 9): distractors of any hue as hard negatives. The shipped
# networks take an object within about 55° of the cube's rendered hue for a cube: every
# `realistic` trial that ends over a distractor ends over the purple one, at night, where the
# night light turns purple from 287° to 316° (the hue sweep of
# reports/cpu/reality-gap/probes/README.md, "Which colours the networks take for a cube").
# Here both Siamese networks get one epoch (lr 3e-4, fp32) on a fresh draw (32 000 samples) of
# their last stage's recipe with the distractors' colours drawn as hard negatives
# (`dataset.distractor_hue_gap_deg=30`: half palette, half any hue ≥ 30° from the cube's);
# the shipped fine stage is kept (its thresholds recalibrated against the new global network).
#
# Rule, written before any cell ran: the pair goes into models/cpu (and the reported tables
# run once) only if, on validation seed 8 under `realistic` at night (300 trials, against the
# shipped pair run by the same binary), strictly fewer trials end over a distractor and no
# fewer are grasped, and on validation seed 9 unshifted (600 trials, against the shipped
# pair's table seed9-as-blend) it loses at most 3 trials net. Otherwise an ablation row.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} r=runs/probe29au d=data/probe29au
mkdir -p $r
SHIFT="shadows=0.75,texture=0.3,specular=0.4"
common=(--set "dataset.shift=\"$SHIFT\"" --set dataset.shift_fraction=0.5 --set dataset.max_distractors=2
        --set dataset.distractor_hue_gap_deg=30)
gen() {  # view seed extra...
  local view=$1 seed=$2; shift 2
  local res=(); [[ -d $d/$view ]] && res=(--resume)
  [[ -f $d/$view/.done ]] || { $clf gen-dataset --config configs/cpu.toml --view $view --samples 32000 \
    --seed $seed "${common[@]}" "$@" --out $d/$view "${res[@]}" && touch $d/$view/.done; }
}
gen global 45
gen local 47 --set local.goal_fraction=0.5 --set local.goal_sigma=0.01
for view in global local; do
  out=$r/$view; res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
  extra=(); [[ $view == global ]] && extra=(--set 'loss.value_target="v_eta"' --set augment.crop_fraction=0.95)
  [[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d/$view --out $out --siamese \
    --init models/cpu/$view-siamese.safetensors --epochs 1 --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
    --set 'train.precision="fp32"' "${extra[@]}" "${res[@]}" && touch $out/.done; }
  [[ -f $r/$view-f16.safetensors ]] || $clf export --checkpoint $out/best.safetensors --out $r/$view-f16.safetensors --half
done
G=$r/global-f16.safetensors L=$r/local-f16.safetensors F=$r/fine-f16.safetensors
cp -n models/cpu/local-fine-siamese.safetensors $F; cp -n models/cpu/local-fine-siamese.json ${F%.safetensors}.json
printf '[views]\nlocal_crop = 116\n' > $r/fine-crop.toml
[[ -f $r/local-f16.thresholds.json ]] || $clf thresholds --global $G --local $L > $r/thresholds.log 2>&1
[[ -f $r/fine-f16.thresholds.json ]] || $clf thresholds --global $G --local $F --sim-config $r/fine-crop.toml > $r/thresholds-fine.log 2>&1
table() {  # out seed trials global local fine extra...
  local o=$1 seed=$2 n=$3 g=$4 l=$5 f=$6; shift 6
  [[ -f $o/table2.json ]] || $clf eval --table2 --seed $seed --trials $n --siamese-global $g --siamese-local $l \
    --siamese-fine $f --fine-crop 116 --fine-blend --threads 1 "$@" --out $o --force > $o.log 2>&1
}
M=models/cpu
table $r/s8-night-realistic-shipped 8 300 $M/global-siamese.safetensors $M/local-siamese.safetensors \
  $M/local-fine-siamese.safetensors --shift realistic --lighting night &
table $r/s8-night-realistic 8 300 $G $L $F --shift realistic --lighting night
wait
scripts/compare-table2 $r/s8-night-realistic-shipped/table2.json $r/s8-night-realistic/table2.json | tee $r/s8-compare.md
table $r/s9-day 9 300 $G $L $F --lighting day &
table $r/s9-night 9 300 $G $L $F --lighting night
wait
echo PROBE29AU DONE
