#!/usr/bin/env bash
# Probe 29aw (validation seeds 8 and 9): hard negatives in the band next to the cube's hue.
# The shipped networks (probe 29av's, row H2) had one epoch on distractors of any hue at least
# 30° from the cubes' red; a hue sweep of them on seed 8's two night trials over the purple box
# moved the band they take for a cube by a few degrees only, and one trial (131) still ends
# over it. Of H2's drawn hues (uniform over the 300° beyond the gap) one in twelve lies in the
# band the networks take for a cube (to 55° toward magenta of the cube's rendered hue; toward
# orange, to 30°, the gap's edge); the night light puts the palette's purple at 316°.
# Here every drawn hue lies 30°–75° from the cubes' on either side (`distractor_hue_band_deg =
# 45`: the band's outer edge plus a margin), half the distractors still the palette's: both
# Siamese networks one more epoch (lr 3e-4, fp32, `augment.hue=0.02` as H2) from models/cpu on
# fresh draws (global seed 55, local seed 57, 32 000 each) of H2's recipe with that band; the
# shipped fine stage recalibrated against the new global network.
#
# Rule, written before any cell ran: the pair goes into models/cpu (after its reported tables,
# run once) only if, on validation seed 8 under `realistic` at night (300 trials, against the
# shipped pair's table of probe 29av, the same binary lineage), strictly fewer trials end over a
# distractor (shipped: 1) and no fewer are grasped (296), and on validation seed 9 unshifted
# (600 trials, against probe 29av's s9-day and s9-night, 588) it loses at most 3 trials net.
# Otherwise an ablation row.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} r=runs/probe29aw d=data/probe29aw base=runs/probe29av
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
gen global 55
gen local 57 --set local.goal_fraction=0.5 --set local.goal_sigma=0.01
for view in global local; do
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
echo PROBE29AW DONE
