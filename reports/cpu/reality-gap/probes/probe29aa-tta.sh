#!/usr/bin/env bash
# Probe 29aa (no closed loop first): test-time augmentation of the local network. Training
# draws a random crop of 180/224 of the view's side anywhere in it (train::augment), the servo
# takes the centre one. Averaging V-hat and dV-hat over five crops of the training distribution
# (the centre and four offset by +-8 px in x and y; +-15.7 px is the range training draws)
# is the cheapest ensemble there is: if the local network's error near the goal is partly the
# variance of one crop's estimate, the mean of five is lower. It costs five local passes.
#
# Question: on a local set the shipped network never trained on (data/probe29p/local32,
# seed 11, 160 px; its first 4 shards, 8 000 samples), is the five-crop mean's near-goal
# RMSE (true V_eta < 0.1) lower than the centre crop's?
#
# Rule, written before it ran: a closed-loop probe of the five-crop mean follows only if its
# near-goal RMSE of V-hat and of dV-hat are both at least 10 % below the centre crop's, and its
# RMSE over all samples is no more than 3 % above. Otherwise it is an ablation row and nothing
# changes. Delta (8 px) was set before any number was seen.
set -euo pipefail
cd /work/main
mkdir -p runs/probe29aa
cargo run --release --example tta_probe -- data/probe29p/local32 models/cpu/local-siamese.safetensors 4 8 \
  > runs/probe29aa/table.txt 2> runs/probe29aa/log.txt
cat runs/probe29aa/table.txt
echo PROBE29AA DONE
