#!/usr/bin/env bash
# Probe 29v (validation seeds 8 and 5): two local stages. Probe 29s's 96 px network (C6)
# grasped 590 of 600 on seed 8 where every 130 px network grasped 583-586, and lost 3 net
# under `realistic` on seed 5, two of them (day 8, day 28) after it took over at the paper's
# hand-over, where a cube need not lie whole in its tighter crop. The fine local stage
# (src/servo/fine.rs) keeps the shipped local network from the hand-over down and gives the
# estimate to C6 once the shipped network's V̂ < ζ_f, C6's own calibrated ζ (0.201: where
# the cube lies whole in its 96 px crop, `clf thresholds` on seed 7 with crop96.toml), back
# above ζ_f + ρ_f; the convergence value, settle tolerances and rest rule are C6's
# calibration's, the global <-> local ζ and ρ the shipped pair's. Nothing here was chosen
# on the cells below.
#
# Rule, written before any cell ran: the fine stage goes into the shipped set-up only if,
# against the shipped pair on the same trials, (a) seed 8 unshifted (600 trials) gains
# grasps at McNemar p <= 0.1, and (b) seed 5 under `realistic` (120 trials) loses at most 2
# trials net. (29r's rule, against the pair the stage would change.) The shipped pair's
# cells: seed8-j-shipped (583) and seed5-t-shipped-realistic (116), rerun here first with
# this binary (no fine stage) to check that it changes nothing without one.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} r=runs/probe29v p=reports/cpu/reality-gap/probes
mkdir -p $r
G=models/cpu/global-siamese.safetensors L=models/cpu/local-siamese.safetensors
F=runs/probe29r/crop96-f16.safetensors
run() { local out=$r/$1; shift; [[ -f $out/table2.json ]] || $clf eval --table2 --siamese-global $G --siamese-local $L "$@" --out $out --force > $out.log 2>&1; }
run seed5-shipped-none --seed 5 --trials 30
run seed5-fine-realistic --seed 5 --trials 60 --shift realistic --siamese-fine $F --fine-crop 96
run seed8-fine --seed 8 --trials 300 --siamese-fine $F --fine-crop 96
run seed5-fine-none --seed 5 --trials 30 --siamese-fine $F --fine-crop 96
echo PROBE29V DONE
