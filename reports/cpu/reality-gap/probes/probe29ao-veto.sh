#!/usr/bin/env bash
# Probe 29ao (closed loop): the global network's veto (`hotswap.veto`, src/servo/hotswap.rs).
# In the two validation seed-8 night trials under `realistic` that end over a distractor (125,
# 131; probe 29am), the global network hands over near the goal cube and the local one drives
# to a distractor, its V̂ falling to 0.016-0.018 while the global V̂, run as a monitor on the
# same frames, reads 0.45-1.27 (the true V_eta 0.7-1.2): the global network sees that the goal
# cube is not under the tool. With the veto the local network hands control back when the
# global V̂, run every `monitor_every` = 4 steps while the local one drives, has averaged above
# `veto` over the last `veto_s` = 0.5 s (the monitor's window, `monitor.window_s`). `veto` is
# 0.425, the pair's own calibration (seed 7, models/cpu/local-siamese.thresholds.json): the q05
# of the global V̂ with the cube outside the local crop, the `exit` whose midpoint with the
# at-goal q95 is ζ. Replayed, 131 grasps and 125 leaves the distractor (ends failed 8 cm from
# the cube after four vetoes); nothing else was run before the rule.
#
# Rule, written before any table ran: the veto becomes the default (the calibration writing it
# as its `exit`, monitor_every 4) only if, paired with the shipped pair's tables of this
# session's binaries (the veto off changes no trial: tests/hotswap.rs), (1) validation seed 8
# under `realistic` (600; control runs/probe29al-s8-realistic-shipped, 575) gains at least 2
# net with fewer trials over a distractor and no more divergences; (2) seed 8 unshifted (600;
# control runs/probe29ai/s8-calibrated, 592) loses at most 2 net; (3) seed 9 under `realistic`
# (240; control runs/probe29ai/s9-calibrated-realistic, 232) loses at most 2 net with no more
# over a distractor. Otherwise an ablation row and the option stays, off.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} M=models/cpu r=runs/probe29ao
mkdir -p $r
printf '[hotswap]\nmonitor_every = 4\nveto = 0.425\nveto_s = 0.5\n' > $r/servo-veto.toml
run() {
  local tag=$1; shift
  [[ -f $r/$tag/table2.json ]] || $clf eval --table2 "$@" --config $r/servo-veto.toml --threads 1 \
    --siamese-global $M/global-siamese.safetensors --siamese-local $M/local-siamese.safetensors \
    --out $r/$tag > $r/$tag.log 2>&1
}
run s8-realistic --seed 8 --trials 300 --shift realistic &
run s8 --seed 8 --trials 300
wait
run s9-realistic --seed 9 --trials 120 --shift realistic
echo PROBE29AO DONE
