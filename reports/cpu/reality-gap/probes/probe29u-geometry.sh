#!/usr/bin/env bash
# Probe 29u (validation seed 8, 99 trials a lighting): which part of `realistic` the shipped
# pair's failed grasps beside a cube come from now that the stopping-distance limit is on.
# The preset, the preset without its camera-geometry families (pose, intrinsics, lens), those
# families alone, and no shift; the same trials in each (TrialShift::draw draws every
# quantity whatever its magnitude). A measurement, so no rule. Run 2026-12-23 at 9d4025b.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} r=runs/probe29u
G=models/cpu/global-siamese.safetensors L=models/cpu/local-siamese.safetensors
geo=camera_mm=5,camera_deg=0.5,focal_pct=1,principal_px=4,distortion_k1=-0.05
nogeo=camera_mm=0,camera_deg=0,focal_pct=0,principal_px=0,distortion_k1=0
run() { local out=$r/$1; shift; [[ -f $out/table2.json ]] || $clf eval --table2 --siamese-global $G --siamese-local $L --seed 8 --trials 99 "$@" --out $out --force > $out.log 2>&1; }
run seed8-realistic --shift realistic
run seed8-realistic-nogeo --shift realistic,$nogeo
run seed8-geo --shift $geo
run seed8-none
echo PROBE29U DONE
