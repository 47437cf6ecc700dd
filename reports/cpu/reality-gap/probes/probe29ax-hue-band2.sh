#!/usr/bin/env bash
# Probe 29ax (validation seeds 8 and 9): a second epoch of probe 29aw's band negatives.
# Probe 29aw (one epoch with every drawn hue 30°–75° from the cubes', from the shipped
# networks) failed its rule by its first clause alone: on seed 8 under `realistic` at night
# 297 against 296 grasped, but trial 131 still ends over the purple box (7.5 cm from the cube
# against 10.9 cm), while 125, 5.4 cm off toward the box before, grasps; seed 9 by day 295
# against 295. Here 29aw's two networks (its f16 exports) get one more epoch of the same recipe
# on fresh draws (global seed 59, local seed 61, 32 000 each); everything else as 29aw.
#
# Rule, written before any cell ran (29aw's, against the shipped networks, probe 29av's): the
# pair goes into models/cpu (after its reported tables, run once) only if, on validation seed 8
# under `realistic` at night (300 trials), strictly fewer trials end over a distractor
# (shipped: 1) and no fewer are grasped (296), and on validation seed 9 unshifted (600 trials,
# against probe 29av's s9-day and s9-night, 588) it loses at most 3 trials net. Otherwise an
# ablation row.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} r=runs/probe29ax d=data/probe29ax base=runs/probe29av
mkdir -p $r
SHIFT="shadows=0.75,texture=0.3,specular=0.4"
common=(--set "dataset.shift=\"$SHIFT\"" --set dataset.shift_fraction=0.5 --set dataset.max_distractors=2
        --set dataset.distractor_hue_gap_deg=30 --set dataset.distractor_hue_band_deg=45)
gen() {  # view seed extra...
  local view=$1 seed=$2; shift 2
  local res=(); [[ -d $d/$view ]] && res=(--resume)
  [[ -f $d/$view/.done ]] || { $clf gen-dataset --config configs/cpu.toml --view $view --samples 32000 \
    --seed $seed "${common[@]}" "$@" --out $d/$view "${res[@]}" && touch $d/$view/.done; }
}
gen global 59
gen local 61 --set local.goal_fraction=0.5 --set local.goal_sigma=0.01
for view in global local; do
  out=$r/$view; res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
  extra=(); [[ $view == global ]] && extra=(--set 'loss.value_target="v_eta"' --set augment.crop_fraction=0.95)
  [[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d/$view --out $out --siamese \
    --init runs/probe29aw/$view-f16.safetensors --epochs 1 --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
    --set 'train.precision="fp32"' --set augment.hue=0.02 "${extra[@]}" "${res[@]}" && touch $out/.done; }
  [[ -f $r/$view-f16.safetensors ]] || $clf export --checkpoint $out/best.safetensors --out $r/$view-f16.safetensors --half
done
G=$r/global-f16.safetensors L=$r/local-f16.safetensors F=$r/fine-f16.safetensors
cp -n models/cpu/local-fine-siamese.safetensors $F; cp -n models/cpu/local-fine-siamese.json ${F%.safetensors}.json
printf '[views]\nlocal_crop = 116\n' > $r/fine-crop.toml
[[ -f $r/local-f16.thresholds.json ]] || $clf thresholds --global $G --local $L > $r/thresholds.log 2>&1 &
[[ -f $r/fine-f16.thresholds.json ]] || $clf thresholds --global $G --local $F --sim-config $r/fine-crop.toml > $r/thresholds-fine.log 2>&1
wait
table() {  # out seed trials extra...
  local o=$1 seed=$2 n=$3; shift 3
  [[ -f $o/table2.json ]] || $clf eval --table2 --seed $seed --trials $n --siamese-global $G --siamese-local $L \
    --siamese-fine $F --fine-crop 116 --fine-blend --threads 1 "$@" --out $o --force > $o.log 2>&1
}
table $r/s8-night-realistic 8 300 --shift realistic --lighting night &
table $r/s9-day 9 300 --lighting day
wait
table $r/s9-night 9 300 --lighting night
scripts/compare-table2 $base/s8-night-realistic/table2.json $r/s8-night-realistic/table2.json | tee $r/s8-compare.md
scripts/compare-table2 $base/s9-day/table2.json $r/s9-day/table2.json | tee $r/s9-day-compare.md
scripts/compare-table2 $base/s9-night/table2.json $r/s9-night/table2.json | tee $r/s9-night-compare.md
echo PROBE29AX DONE
