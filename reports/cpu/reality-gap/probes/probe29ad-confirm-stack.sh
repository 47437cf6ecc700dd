#!/usr/bin/env bash
# Probe 29ad (validation seed 9, never used before): does probe 29ac's `stack` hold on
# trials that did not choose it? `stack` is the shipped local Siamese network given two
# fine-tuning epochs on fresh draws dense in the last centimetre (probe 29ab, seed 23; 29ac,
# seed 24: local.goal_fraction = 0.5, local.goal_sigma = 0.01). On seed 8, which selected it
# among 29ab/29ac's networks, it grasped 592 of 600 against the shipped pair's 586 (lost 1,
# gained 7, p = 0.070); on seed 5 under `realistic` 115 of 120 against 116 (lost 3, gained 2).
# Seed 8 cannot confirm what seed 8 chose, so this runs a fresh validation seed: 300 trials
# a lighting, unshifted and under `realistic`, the shipped pair and `stack` (the same global
# network, each local network with its own seed-7 calibration), the same binary.
#
# Rule, written before any cell ran: `stack` replaces the shipped local Siamese network, and
# its two last-centimetre epochs enter the recipe for both local networks (the reported
# tables then rerun once), only if on seed 9, pooled over the unshifted and the `realistic`
# table (1 200 paired trials), it gains more trials than it loses against the shipped pair
# with McNemar's exact two-sided p <= 0.1 on the pooled discordant pairs, and loses no more
# than 2 trials net in either table. Otherwise it stays an ablation row.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../../../.."
clf=${CLF:-target/release/clf} r=runs/probe29ad
mkdir -p $r
G=models/cpu/global-siamese.safetensors
cell() {  # name, local network, its thresholds, extra eval args...
  local name=$1 L=$2 T=$3; shift 3
  local o=$r/$name
  [[ -f $o/table2.json ]] || $clf eval --table2 --seed 9 --trials 300 --siamese-global $G \
    --siamese-local $L --thresholds $T "$@" --out $o --force > $o.log 2>&1
}
S=runs/probe29ac/stack-f16
cell seed9-shipped models/cpu/local-siamese.safetensors models/cpu/local-siamese.thresholds.json
cell seed9-stack $S.safetensors $S.thresholds.json
cell seed9-shipped-realistic models/cpu/local-siamese.safetensors models/cpu/local-siamese.thresholds.json --shift realistic
cell seed9-stack-realistic $S.safetensors $S.thresholds.json --shift realistic
for t in seed9 seed9-realistic; do
  scripts/compare-table2 ${r}/${t/seed9/seed9-shipped}/table2.json ${r}/${t/seed9/seed9-stack}/table2.json | tee $r/$t-compare.md
done
# The pooled test: exact two-sided McNemar (binomial) on the discordant pairs of both tables.
python3 - "$r" <<'PY'
import math, re, sys
r = sys.argv[1]
lost = gained = 0
nets = []
for t in ("seed9", "seed9-realistic"):
    row = next(l for l in open(f"{r}/{t}-compare.md") if l.startswith("| Siam."))
    cells = [c.strip() for c in row.strip().strip("|").split("|")]
    l, g = int(cells[3]), int(cells[4])
    print(f"{t}: lost {l}, gained {g}, net {g - l}")
    lost += l; gained += g; nets.append(g - l)
n, k = lost + gained, min(lost, gained)
p = min(1.0, 2 * sum(math.comb(n, i) for i in range(k + 1)) / 2 ** n) if n else 1.0
print(f"pooled: lost {lost}, gained {gained}, McNemar exact two-sided p = {p:.4f}")
holds = gained > lost and p <= 0.1 and min(nets) >= -2
print("the rule holds: stack is shipped" if holds else "the rule fails: stack stays an ablation row")
PY
echo PROBE29AD DONE
