#!/usr/bin/env bash
# Probe 29p (Table I, no closed loop): coordinate channels trained from the start. Probe 29o's
# fine-tune left conv1's coordinate weights at 1.7 % of the image weights' size after one epoch
# from zero, so it did not test whether the network can use them. Here two local Siamese networks
# are trained from scratch, the same recipe (configs/train_cpu.toml, 4 cosine epochs, fp32, one
# thread each, side by side) on the same 32 000 samples (configs/cpu.toml, local view, seed 11:
# ablation row V's set), with and without `model.coord_channels`, and compared on their held-out
# split (Table I, near-goal subset V_eta < 0.1, neighbour subset).
#
# Rule, written before either ran: coordinate channels earn a full-recipe run (a new local base
# training and its stages) only if the near-goal RMSE of V-hat and of dV-hat are both at least
# 10 % below the control's, with the overall RMSE of V-hat no more than 3 % above it.
# Otherwise the result is an ablation row and the recipe is unchanged.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} d=data/probe29p/local32 r=runs/probe29p
mkdir -p $r
res=(); [[ -d $d ]] && res=(--resume)
[[ -f $d/.done ]] || { $clf gen-dataset --config configs/cpu.toml --view local --seed 11 --samples 32000 --out $d "${res[@]}" && touch $d/.done; }
train_one() {
  local name=$1; shift
  local out=$r/$name res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
  [[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data $d --out $out --siamese \
    --set train.epochs=4 --set 'train.precision="fp32"' --set train.threads=1 "$@" "${res[@]}" > $out.log 2>&1 && touch $out/.done; }
}
train_one control & a=$!
train_one coords --set model.coord_channels=true & b=$!
wait $a; wait $b
$clf eval --table1 --data $d --model $r/control/best.safetensors --model $r/coords/best.safetensors \
  --near-goal 0.1 --out $r/table1 > $r/table1.log 2>&1
echo PROBE29P DONE
