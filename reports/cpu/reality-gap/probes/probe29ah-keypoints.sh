#!/usr/bin/env bash
# Probe 29ah (Table I, no closed loop): keypoints, a spatial soft-argmax of the local network's
# third stage (`model.keypoints`: 32 learned 1 x 1 maps of its 10 x 10 map at 160 px, each
# reduced to where it fires, appended to the pooled features). The shipped local network's
# trunk barely says where the goal cube lies relative to the tool (Table I's "trunk sees":
# cube offset RMSE / sd 0.83), and its non-grasps are stops between two cubes, where the
# pooled features hold both cubes' responses summed. Coordinate channels (29o, 29p), a 4 x 4
# pooled grid (row G) and attention pooling (29y, 29z) gave the head the position in other
# ways; keypoints hand it each map's peak as two numbers (Levine et al. 2016).
# Two local Siamese networks from scratch, the same recipe as 29p (configs/train_cpu.toml,
# 4 cosine epochs, fp32, one thread each, side by side) on the same 32 000 samples
# (configs/cpu.toml, local view, seed 11), with and without keypoints; Table I on their
# held-out split (near-goal subset V_eta < 0.1, neighbour subset).
#
# Rule, written before either ran: keypoints earn a full-recipe run (a new local base
# training and its stages, in a later session) only if the neighbour subset's RMSE of V-hat
# and of dV-hat are both at least 10 % below the control's, with the near-goal RMSE of V-hat
# and the overall RMSE of V-hat each no more than 3 % above the control's. Otherwise the
# result is an ablation row and the recipe is unchanged.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} d=data/probe29ah/local32 r=runs/probe29ah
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
train_one keypoints --set model.keypoints=true & b=$!
wait $a; wait $b
$clf eval --table1 --data $d --model $r/control/best.safetensors --model $r/keypoints/best.safetensors \
  --near-goal 0.1 --out $r/table1 > $r/table1.log 2>&1
echo PROBE29AH DONE
