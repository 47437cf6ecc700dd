#!/usr/bin/env bash
# Probe 29z (Table I, no closed loop): attention pooling trained from the start. Probe 29y's
# fine-tune left the pooling's logit weights at most 0.006 after one epoch from zero (uniform
# location weights), so it did not test whether the network can use them. As probe 29p did for
# the coordinate channels: a local Siamese network trained from scratch with
# `model.attention_pool = true`, the same recipe as 29p's control (configs/train_cpu.toml,
# 4 cosine epochs, fp32, one thread) on the same 32 000 samples (configs/cpu.toml, local view,
# seed 11: ablation row V's set), compared with 29p's control on their held-out split (Table I,
# near-goal subset V_eta < 0.1, neighbour subset).
#
# Rule, written before it ran (29p's): attention pooling earns a full-recipe run only if the
# near-goal RMSE of V-hat and of dV-hat are both at least 10 % below the control's, with the
# overall RMSE of V-hat no more than 3 % above it. Otherwise the result is an ablation row.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} d=data/probe29p/local32 r=runs/probe29z
mkdir -p $r
out=$r/attention res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
[[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d --out $out --siamese \
  --set train.epochs=4 --set 'train.precision="fp32"' --set train.threads=1 \
  --set model.attention_pool=true "${res[@]}" > $out.log 2>&1 && touch $out/.done; }
$clf eval --table1 --data $d --model runs/probe29p/control/best.safetensors --model $out/best.safetensors \
  --near-goal 0.1 --out $r/table1 > $r/table1.log 2>&1
echo PROBE29Z DONE
