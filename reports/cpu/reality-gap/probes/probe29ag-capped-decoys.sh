#!/usr/bin/env bash
# Probe 29ag (validation seeds 7, 8 and 5): probe 29af's decoys with their labels capped.
# 29af's epoch on poses about distractors made the hand-over accept a distractor under the
# tool 83 % less often (6.61 % -> 1.14 % of held-out decoys far from a goal) but cost
# precision about the cubes (RMSE V-hat 0.068 -> 0.107; seed 9 net -7): the decoys' large
# labels took the epoch's loss. The servo needs only V-hat above zeta + rho of a decoy.
# `capped` is 29af's run again (the same set, seed 26; the shipped local Siamese network
# as init; one epoch, lr 3e-4, fp32) with `loss.value_cap = 1.0` (three times zeta, chosen
# before any cell ran): samples with V_eta > 1 train toward V_eta = 1 and a zero gradient.
# Seed 9 made 29af's decision, so this one is made on seeds 8 and 5.
#
# Rule, written before any cell ran: `capped` replaces the shipped local Siamese network
# (the stage then enters the recipe for both local networks and the reported tables rerun
# once) only if (1) on 29af's held-out decoy set (seed 27) the share of decoys with
# V_eta >= zeta that V-hat puts below zeta is at most 70 % of the shipped network's
# (6.61 %) and the RMSE of V-hat on the poses about cubes at most 1.1 times its (0.068);
# and (2) against the shipped network on seed 8 unshifted (300 trials a lighting; probe
# 29ac's `stack` table, the shipped network bit for bit) and seed 5 under `realistic` and
# `distractors=2` (60 a lighting), pooled over the 840 paired trials it loses at most 2
# trials net, no table loses more than 3 net, and no more trials end over a distractor.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../../../.."
clf=${CLF:-target/release/clf} r=runs/probe29ag P=reports/cpu/reality-gap/probes
mkdir -p $r
G=models/cpu/global-siamese.safetensors S=models/cpu/local-siamese
[[ -f data/probe29af/decoys/.done ]] || { echo "run probe29af-decoys.sh first (its set)"; exit 2; }
out=$r/capped res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
[[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data data/probe29af/decoys --out $out \
  --siamese --init $S.safetensors --epochs 1 --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
  --set 'train.precision="fp32"' --set loss.value_cap=1.0 "${res[@]}" && touch $out/.done; }
L=$r/capped-f16.safetensors
[[ -f $L ]] || $clf export --checkpoint $out/best.safetensors --out $L --half
[[ -f ${L%.safetensors}.thresholds.json ]] || $clf thresholds --global $G --local $L > $r/capped-thresholds.log 2>&1
zc() { python3 -c "import json,sys; t=json.load(open(sys.argv[1])); print(t['zeta'], t['converge_value'])" "$1"; }
cargo build --release --example decoy_probe 2>/dev/null
read -r z0 c0 < <(zc $S.thresholds.json); read -r z1 c1 < <(zc ${L%.safetensors}.thresholds.json)
target/release/examples/decoy_probe data/probe29af/heldout $z0 $c0 $S.safetensors | tee $r/openloop.txt
target/release/examples/decoy_probe data/probe29af/heldout $z1 $c1 $L | tee -a $r/openloop.txt
cell() {  # name, local network, its thresholds, seed, trials, extra eval args...
  local o=$r/$1 l=$2 t=$3 seed=$4 n=$5; shift 5
  [[ -f $o/table2.json ]] || $clf eval --table2 --seed $seed --trials $n --siamese-global $G \
    --siamese-local $l --thresholds $t "$@" --out $o --force > $o.log 2>&1
}
T=${L%.safetensors}.thresholds.json
cell seed8 $L $T 8 300
cell seed5-realistic $L $T 5 60 --shift realistic
cell seed5-distractors2 $L $T 5 60 --shift distractors=2
cell seed5-distractors2-shipped $S.safetensors $S.thresholds.json 5 60 --shift distractors=2
scripts/compare-table2 $P/seed8-ac-stack/table2.json $r/seed8/table2.json | tee $r/seed8-compare.md
scripts/compare-table2 $P/seed5-ac-stack-realistic/table2.json $r/seed5-realistic/table2.json | tee $r/seed5-realistic-compare.md
scripts/compare-table2 $r/seed5-distractors2-shipped/table2.json $r/seed5-distractors2/table2.json | tee $r/seed5-distractors2-compare.md
echo PROBE29AG DONE
