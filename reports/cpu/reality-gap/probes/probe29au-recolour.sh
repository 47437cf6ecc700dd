#!/usr/bin/env bash
# Probe 29au's diagnosis (a measurement, no rule): which colours the shipped Siamese pair takes
# for a cube. The four `realistic` night trials that end over a distractor (reported seeds
# 2019/19 and 2020/17, validation seed 8/125 and 8/131) replayed step for step
# (`clf servo --trial`) with the purple palette colour replaced, by a binary built with
# probe29au-recolour.patch (the CLF_PURPLE variable): first by each other palette colour,
# then, on the validation trials, by HSV(h, 0.71, 0.62) (purple's saturation and value) for
# albedo hues h, at night and by day. Everything else in each trial is drawn as before.
set -euo pipefail
cd /work/main
w=${WORKTREE:-/tmp/clf-recolour}
# PAIR=runs/probe29av: that probe's pair ({global,local,fine}-f16.safetensors) instead of the
# shipped one, on the validation trials only (after its decision, a measurement).
pair=${PAIR:-}
if [[ -n $pair ]]; then
  r=$pair/recolour G=$pair/global-f16.safetensors L=$pair/local-f16.safetensors F=$pair/fine-f16.safetensors
  trials=("8 125 300" "8 131 300")
else
  r=runs/probe29au/recolour G=models/cpu/global-siamese.safetensors L=models/cpu/local-siamese.safetensors
  F=models/cpu/local-fine-siamese.safetensors trials=("2019 19 60" "2020 17 60" "8 125 300" "8 131 300")
fi
if [[ ! -x $w/target/release/clf ]]; then
  [[ -d $w ]] || git worktree add --detach "$w" HEAD
  [[ -e $w/.deps ]] || ln -s "$PWD/.deps" "$w/.deps"  # libtorch from scripts/setup
  git -C "$w" apply "$PWD/reports/cpu/reality-gap/probes/probe29au-recolour.patch"
  (cd "$w" && cargo build --release --locked --bins)
fi
clf=$w/target/release/clf
mkdir -p $r/scenes
run() {  # seed index trials lighting name [albedo]
  local s=$1 i=$2 n=$3 l=$4 name=$5 sc=$r/scenes/$1-$2.toml o=$r/$1-$2-$4-$5
  [[ -f $sc ]] || $clf scene trial --seed $s --index $i --trials $n --lighting night --out $sc
  [[ -f $o/summary.json ]] || env ${6:+CLF_PURPLE=$6} $clf servo --sim --global $G --local $L --fine $F --fine-crop 116 \
    --fine-blend --scene $sc --lighting $l --shift realistic --trial $s/$i --threads 1 --no-animation \
    --out $o > $o.log 2>&1
  python3 -c "import json,sys; d=json.load(open('$o/summary.json')); print('$s/$i $l $name:', d['outcome'], '-', d['reason'])"
}
palette=("0.10,0.25,0.80" "0.12,0.60,0.18" "0.90,0.80,0.12" "0.88,0.88,0.86" "0.12,0.12,0.13")
names=(blue green yellow white grey)
for t in "${trials[@]}"; do
  run $t night purple
  for k in 0 1 2 3 4; do run $t night ${names[$k]} ${palette[$k]}; done
done
hsv() { python3 -c "import colorsys; print(','.join('%.4f' % x for x in colorsys.hsv_to_rgb($1 / 360, 0.71, 0.62)))"; }
for t in "8 125 300" "8 131 300"; do
  for h in 240 260 270 280 290 300 310 320 330 345 15 30 45 60 75; do run $t night hue$h "$(hsv $h)"; done
  run $t day purple
  for h in 300 320 340 30 60; do run $t day hue$h "$(hsv $h)"; done
done
