#!/usr/bin/env bash
# Probe 29x (validation seeds 8 and 5): a dwell time after each switch. Where the global V̂
# says the cube is near (< ζ) and the local V̂ says it is not (> ζ + ρ, with the shipped
# pair's ρ at its floor of 0.02), section III-D's hysteresis hands control back and forth
# every few steps: in the shipped pair's validation runs, 6 of seed 8's 600 trials switch more
# than 10 times (night 184: 23 switches), and seed 5's day 33 under `realistic` ends in a
# failed grasp after 11. A switch inside the 0.2 s blend also restarts the blend from the
# other network's full command, a jump in θ̇. With `hotswap.dwell_s = 0.5` (dwell05.toml: one
# progress-monitor window, chosen before any run), no switch follows another within 0.5 s.
#
# Rule, written before any cell ran: dwell_s = 0.5 becomes the built-in default only if,
# pooled over seed 8 unshifted (600 trials) and seed 5 under `realistic` (120), against the
# shipped pair on the same trials (probe 29w's runs with stall_s = 2, the default, which this
# binary reproduces at dwell_s = 0: the servo changed only by the new field since), it gains
# at least one trial, loses no more than it gains, and no trial it changes ends diverged or
# over a distractor.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} r=runs/probe29x p=reports/cpu/reality-gap/probes
mkdir -p $r
G=models/cpu/global-siamese.safetensors L=models/cpu/local-siamese.safetensors
run() { local out=$r/$1; shift; [[ -f $out/table2.json ]] || $clf eval --table2 --siamese-global $G --siamese-local $L --config $p/dwell05.toml "$@" --out $out --force > $out.log 2>&1; }
run seed5-dwell-realistic --seed 5 --trials 60 --shift realistic
run seed8-dwell --seed 8 --trials 300
echo PROBE29X DONE
