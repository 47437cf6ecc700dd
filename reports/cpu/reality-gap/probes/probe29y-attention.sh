#!/usr/bin/env bash
# Probe 29y (validation seeds 8 and 5): attention pooling in the local network. The shipped
# pair's non-grasps under the local network stop 2-5 cm from the target with another cube
# behind it, and the network put back at those stops adds the far cube's pull at full strength
# (probe README, "Where the local network stops"): global average pooling hands the head the
# sum of both cubes' features, where eq. (2) takes the least goal value. With
# `model.attention_pool = true` the trunk's last map is pooled with weights softmax(w·x + b)
# over its locations (a 1x1 convolution to one logit a location), so the head can take one
# cube's features; --init starts w and b at zero, i.e. uniform weights, the average pool, so
# the fine-tune starts from the shipped network's function. The shipped local Siamese network
# is fine-tuned 1 epoch (fp32, lr 3e-4) on probe 29j's control set, as probe 29o's control
# was; the shipped global network stays; calibrated on seed 7 (`clf thresholds`).
# The control is probe 29o's control network (the same fine-tune without the change), its
# tables rerun with this binary (the stalled-global hand-over is the default since).
#
# Rule, written before any cell ran: attention pooling goes into the recipe only if, against
# the control, (a) seed 8 unshifted (600 trials) gains grasps at McNemar p <= 0.1, and (b) seed 5
# under `realistic` (120 trials) loses at most 2 trials net.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} d=data/probe29j r=runs/probe29y
mkdir -p $r
G=models/cpu/global-siamese.safetensors
out=$r/attention; res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
[[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d/control --out $out --siamese \
  --init models/cpu/local-siamese.safetensors --epochs 1 --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
  --set 'train.precision="fp32"' --set model.attention_pool=true "${res[@]}" && touch $out/.done; }
L=$r/attention-f16.safetensors
[[ -f $L ]] || $clf export --checkpoint $out/best.safetensors --out $L --half
[[ -f ${L%.safetensors}.thresholds.json ]] || $clf thresholds --global $G --local $L > $r/attention-thresholds.log 2>&1
C=runs/probe29o/control-f16.safetensors
ev() { local name=$1 L=$2; shift 2; local out=$r/$name; [[ -f $out/table2.json ]] || $clf eval --table2 --siamese-global $G \
  --siamese-local $L --thresholds ${L%.safetensors}.thresholds.json "$@" --out $out --force > $out.log 2>&1; }
ev seed8-control $C --seed 8 --trials 300
ev seed5-control-realistic $C --seed 5 --trials 60 --shift realistic
ev seed8-attention $L --seed 8 --trials 300
ev seed5-attention-realistic $L --seed 5 --trials 60 --shift realistic
echo PROBE29Y DONE
