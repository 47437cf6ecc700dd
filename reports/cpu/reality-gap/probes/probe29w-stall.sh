#!/usr/bin/env bash
# Probe 29w (validation seeds 8 and 5): a stalled global network asks the local one. On seed 8
# 5 of the shipped pair's 17 non-grasps (177 and 203 in both lightings, 295 by day; the same
# with the fine stage, probe 29v) time out under the global network: its V̂ floors above ζ,
# 3-16 cm from the cube, and the paper's rule (global V̂ < ζ) never hands over. With
# `hotswap.stall_s = 2` (stall2.toml; four progress-monitor windows, chosen before any run),
# a global network whose V̂ has not fallen below 95 % of its lowest for 2 s queries the local
# network, which takes over if its V̂ < ζ (the calibration puts ζ = 0.332 below the local V̂
# of a cube outside its crop, q05 0.369); else it asks again 2 s later.
#
# Rule, written before any cell ran: stall_s = 2 becomes the built-in default only if, pooled
# over seed 8 unshifted (600 trials) and seed 5 under `realistic` (120), against the shipped
# pair on the same trials, it gains at least one trial, loses no more than it gains, and no
# trial it changes ends diverged or over a distractor.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} r=runs/probe29w p=reports/cpu/reality-gap/probes
mkdir -p $r
G=models/cpu/global-siamese.safetensors L=models/cpu/local-siamese.safetensors
run() { local out=$r/$1; shift; [[ -f $out/table2.json ]] || $clf eval --table2 --siamese-global $G --siamese-local $L --config $p/stall2.toml "$@" --out $out --force > $out.log 2>&1; }
run seed8-stall --seed 8 --trials 300
run seed5-stall-realistic --seed 5 --trials 60 --shift realistic
echo PROBE29W DONE
