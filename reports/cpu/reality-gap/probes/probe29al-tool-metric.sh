#!/usr/bin/env bash
# Probe 29al (closed loop): the safety filter's change of a command least in the tool's twist
# instead of in joint space (`barrier.metric = "tool"`, src/servo/barrier.rs). At the shipped
# pair's seed-8 stalls (trials 177, 203) the global network's command pushes the fingertips
# into the table with the arm near its reach; the joint-space projection that removes the
# downward part there also removes the part across the table (probe 29ak's stall_probe: the
# command moves the tool 24-48 cm/s toward the cube before the filter, ~0 after). The tool
# metric removes the downward twist and keeps the rest; its constraints, and so its guarantee,
# are the joint metric's. Restarted from the four stalls it slides the tool toward the cube
# (two end 6 cm from it, two pass it and end diverged): whether it helps Table II is this
# probe's question. The shipped pair, its calibration, the same binary otherwise.
# Ran at commit 8464d69, where the option exists; it failed its rule (seed 8: 579 against 592)
# and was taken out of the filter after, so this script needs that commit's binary (CLF=...).
#
# Rule, written before any table ran: `metric = "tool"` becomes the default only if, paired
# with the shipped pair on validation seed 8 unshifted (probe 29ai's calibrated run, this
# binary's tables being the same), it gains at least 3 trials net with fewer timeouts and no
# more divergences, and on validation seed 9 under `realistic` loses at most 2 net with no
# more divergences and no more trials over a distractor. Otherwise an ablation row, and the
# option stays (off).
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} M=models/cpu r=runs/probe29al c=runs/probe29ai
mkdir -p $r
sed 's|^actuation_lag_s = 0.03 |metric = "tool"\nactuation_lag_s = 0.03 |' configs/servo.toml > $r/servo-tool.toml
grep -q '^metric = "tool"' $r/servo-tool.toml
for t in "s8 --seed 8 --trials 300" "s9-realistic --seed 9 --trials 120 --shift realistic"; do
  set -- $t; tag=$1; shift
  [[ -f $r/$tag-tool/table2.json ]] || $clf eval --table2 "$@" --config $r/servo-tool.toml \
    --siamese-global $M/global-siamese.safetensors --siamese-local $M/local-siamese.safetensors \
    --out $r/$tag-tool > $r/$tag-tool.log 2>&1
done
echo PROBE29AL DONE
