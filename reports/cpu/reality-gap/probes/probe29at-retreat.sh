#!/usr/bin/env bash
# Probe 29at (validation seeds 8 and 9): retreat and retry on a stalled global stage
# (`hotswap.retreat_s = 4`, `retreats = 1`: configs/servo-retreat.toml; src/servo/retreat.rs).
# The failure that recurs in both lightings of the validation seeds is the global network's
# stall with the tool pressed on the table 10-30 cm beyond the cube (seed 8 trials 177 and 203,
# seed 9 trials 125 and 240: 8 of the shipped set-up's 21 failures on the two seeds); probes
# 29aj and 29ak found no data that moves it. From the home configuration the same networks
# grasp each of those scenes in 4-6 s. So a global network whose V-hat has not fallen below
# 95 % of its lowest for 4 s (twice `stall_s`, after the local network has been asked and has
# declined) now sends the arm home by a joint-space move through the same clamps and safety
# filter, then reaches again. The 4 s and the one retreat were fixed before any table ran
# (the eight stalled trials above, replayed with it, all grasp: that is what suggested it,
# so they do not count as evidence apart from the tables).
#
# Rule, written before any table ran: the retreat is switched on by default only if, paired
# with the shipped set-up's tables (runs/probe29as/s8, 594, and runs/probe29as/s9, 585; the
# retreat-off path unchanged), (a) seeds 8 and 9 unshifted together (1200 trials) lose at most
# 1 trial and gain at least 4, with no divergence added, and (b) seed 8 under `realistic`
# (600; control runs/probe29as/s8-realistic, 587) loses at most 1 net, with no divergence and
# no more trials over a distractor. Otherwise it stays an option (off) and an ablation row.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} r=runs/probe29at
mkdir -p $r
G=models/cpu/global-siamese.safetensors L=models/cpu/local-siamese.safetensors
F=models/cpu/local-fine-siamese.safetensors
run() {
  local tag=$1 seed=$2 threads=$3; shift 3
  [[ -f $r/$tag/table2.json ]] || $clf eval --table2 --seed $seed --trials 300 "$@" --threads $threads \
    --siamese-global $G --siamese-local $L --siamese-fine $F --fine-crop 116 --fine-blend \
    --config configs/servo-retreat.toml --out $r/$tag > $r/$tag.log 2>&1
}
run s8 8 1 & a=$!
run s9 9 1 & b=$!
wait $a; wait $b
run s8-realistic 8 2 --shift realistic
echo PROBE29AT DONE
