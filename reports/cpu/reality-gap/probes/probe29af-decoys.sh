#!/usr/bin/env bash
# Probe 29af (validation seeds 7, 9 and fresh sets 26, 27): distractors under the tool as
# hard negatives for the local network. The stops over a distractor that are left (seed
# 2019's `realistic` night 19 and `distractors=2` night 19; seed 9's `realistic` day 68) end
# with the local network reading a distractor under the tool as the cube (V̂ 0.017 where V_η
# was 0.73): its training sets place up to two distractors per scene, but draw the tool about
# the cubes, so a distractor is seldom under the tool and never where a grasp would be.
# `dataset.distractor_pose_fraction` draws a fraction of the poses of scenes with
# distractors about one of them as about a cube (goal poses included), labelled by eq. (5)
# over the cubes. `decoys` is the shipped local Siamese network given one epoch (as a
# last-centimetre stage: lr 3e-4, fp32) on a fresh draw (seed 26) of the last-centimetre
# recipe with distractor_pose_fraction = 0.25, calibrated on seed 7.
#
# Rule, written before any cell ran: `decoys` replaces the shipped local Siamese network, and
# the stage enters the recipe for both local networks (the reported tables then rerun once),
# only if (1) on a held-out set of decoy poses (seed 27, every pose of a scene with
# distractors drawn about one; neither network trained on it), among decoys with V_η >= ζ,
# the share with V̂ < ζ falls by at least 30 % of the shipped network's; and (2) on seed 9
# (300 trials a lighting) unshifted, `realistic` and `distractors=2`, against the shipped
# network's tables of probes 29ad/29ae (same global network, same binary's results bit for
# bit), pooled over the 1 800 paired trials it loses at most 2 trials net, no one table
# loses more than 3 net, and the three tables end over a distractor no more often than the
# shipped network's. Otherwise it stays an ablation row.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../../../.."
clf=${CLF:-target/release/clf} r=runs/probe29af
mkdir -p $r
SHIFT="shadows=0.75,texture=0.3,specular=0.4"
RECIPE=(--set "dataset.shift=\"$SHIFT\"" --set dataset.shift_fraction=0.5 --set dataset.max_distractors=2
  --set local.goal_fraction=0.5 --set local.goal_sigma=0.01)
G=models/cpu/global-siamese.safetensors S=models/cpu/local-siamese
gen() {  # folder, seed, samples, decoy fraction
  local d=$1 res=(); [[ -d $d ]] && res=(--resume)
  [[ -f $d/.done ]] || { $clf gen-dataset --config configs/cpu.toml --view local --samples $3 --seed $2 \
    "${RECIPE[@]}" --set dataset.distractor_pose_fraction=$4 --out $d "${res[@]}" && touch $d/.done; }
}
gen data/probe29af/decoys 26 32000 0.25
gen data/probe29af/heldout 27 6000 1.0
out=$r/decoys res=(); [[ -f $out/last.safetensors ]] && res=(--resume)
[[ -f $out/.done ]] || { $clf train --config configs/train_cpu.toml --data data/probe29af/decoys --out $out \
  --siamese --init $S.safetensors --epochs 1 --set train.lr=3e-4 --set train.warmup_epochs=0.1 \
  --set 'train.precision="fp32"' "${res[@]}" && touch $out/.done; }
L=$r/decoys-f16.safetensors
[[ -f $L ]] || $clf export --checkpoint $out/best.safetensors --out $L --half
[[ -f ${L%.safetensors}.thresholds.json ]] || $clf thresholds --global $G --local $L > $r/decoys-thresholds.log 2>&1
# (1) open loop, at each network's own ζ and convergence value.
zc() { python3 -c "import json,sys; t=json.load(open(sys.argv[1])); print(t['zeta'], t['converge_value'])" "$1"; }
cargo build --release --example decoy_probe 2>/dev/null
read -r z0 c0 < <(zc $S.thresholds.json); read -r z1 c1 < <(zc ${L%.safetensors}.thresholds.json)
target/release/examples/decoy_probe data/probe29af/heldout $z0 $c0 $S.safetensors | tee $r/openloop.txt
target/release/examples/decoy_probe data/probe29af/heldout $z1 $c1 $L | tee -a $r/openloop.txt
# (2) closed loop on seed 9.
P=reports/cpu/reality-gap/probes
cell() {  # name, extra eval args...
  local o=$r/$1; shift
  [[ -f $o/table2.json ]] || $clf eval --table2 --seed 9 --trials 300 --siamese-global $G \
    --siamese-local $L --thresholds ${L%.safetensors}.thresholds.json "$@" --out $o --force > $o.log 2>&1
}
cell seed9 ; cell seed9-realistic --shift realistic ; cell seed9-distractors2 --shift distractors=2
scripts/compare-table2 $P/seed9-ad-stack/table2.json $r/seed9/table2.json | tee $r/seed9-compare.md
scripts/compare-table2 $P/seed9-ad-stack-realistic/table2.json $r/seed9-realistic/table2.json | tee $r/seed9-realistic-compare.md
scripts/compare-table2 $P/seed9-ae-distractors2/table2.json $r/seed9-distractors2/table2.json | tee $r/seed9-distractors2-compare.md
echo PROBE29AF DONE
