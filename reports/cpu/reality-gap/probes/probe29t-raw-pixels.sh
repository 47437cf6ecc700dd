#!/usr/bin/env bash
# Probe 29t (validation seeds 8 and 5): the shipped pair with the local view cut from the
# camera's own pixels (`--shift raw_pixels=1`), as the hardware path cuts it from a frame,
# against the simulation's direct view (drawn at 160 px from a 130 px crop, 1.23x the raw
# frame's resolution); `realistic` with and without it; the paper's literal views
# (`views.mode = "from_raw"`: the raw frame at one sample a pixel, then cropped); and probe
# 29s's 96 px network (C6), whose crop the camera's pixels upscale 1.67x. A measurement of
# the benchmark, not a candidate for the recipe: no rule. Run 2026-12-23 at 15fc124 + the
# raw_pixels change.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} r=runs/probe29t
G=models/cpu/global-siamese.safetensors L=models/cpu/local-siamese.safetensors
run() { local out=$r/$1; shift; [[ -f $out/table2.json ]] || $clf eval --table2 --siamese-global $G --siamese-local $L "$@" --out $out --force > $out.log 2>&1; }
run seed8-shipped-rawpixels --seed 8 --trials 300 --shift raw_pixels=1
run seed5-shipped-realistic-old --seed 5 --trials 60 --shift realistic
# (run while the preset briefly held raw_pixels, as plain `realistic`: the same world)
run seed5-shipped-realistic-new --seed 5 --trials 60 --shift realistic,raw_pixels=1
run seed8-shipped-direct --seed 8 --trials 300
run seed5-shipped-direct --seed 5 --trials 30
run seed5-shipped-fromraw --seed 5 --trials 30 --sim-config reports/cpu/reality-gap/probes/from_raw.toml
run seed8-shipped-fromraw --seed 8 --trials 300 --sim-config reports/cpu/reality-gap/probes/from_raw.toml
q=runs/probe29r p=reports/cpu/reality-gap/probes
out=$r/seed8-crop96-zeta-rawpixels; [[ -f $out/table2.json ]] || $clf eval --table2 --seed 8 --trials 300 --siamese-global $G \
  --siamese-local $q/crop96-f16.safetensors --thresholds $q/crop96-zeta-control.thresholds.json --sim-config $p/crop96.toml \
  --shift raw_pixels=1 --out $out --force > $out.log 2>&1
out=$r/seed5-crop96-zeta-realistic-rawpixels; [[ -f $out/table2.json ]] || $clf eval --table2 --seed 5 --trials 60 --siamese-global $G \
  --siamese-local $q/crop96-f16.safetensors --thresholds $q/crop96-zeta-control.thresholds.json --sim-config $p/crop96.toml \
  --shift realistic,raw_pixels=1 --out $out --force > $out.log 2>&1
echo PROBE29T DONE
