#!/usr/bin/env bash
# Probe 29bb (validation seeds 8 and 9): probe 29ba's "retry" with the global pass on the
# converging step's own frame. In probes 29az and 29ba the global network ran on the step
# after the convergence, so every convergence ended one step late, and seed 8's night trial
# 121 (one check, accepted) was lost by that step alone. Now the pass runs on the same frame
# after the step's command, as the monitors do: an accepted convergence ends the run exactly
# where it ends with the check off (tests/converge_check.rs), and only refused trials can
# differ. Same level, zeta + rho; nothing else changed.
#
# Rule, 29ba's, written before any of its tables ran: "retry" becomes the default only if,
# paired with the shipped pair's tables with the check off (probe 29av's s8-night-realistic,
# s9-day, s9-night; probe 29az's s8-day-realistic-off), (1) on seed 8 under `realistic` no
# trial ends over a distractor in either lighting, and each lighting grasps no fewer and
# diverges no more; (2) on seed 9 unshifted (600) it loses at most 2 trials net. Seed 9 runs
# only if (1) holds.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} M=models/cpu r=runs/probe29bb base=runs/probe29av
mkdir -p $r
printf '[hotswap]\nconverge_check = "retry"\n' > $r/retry.toml
table() {  # out seed extra...
  local o=$1 seed=$2; shift 2
  [[ -f $o/table2.json ]] || $clf eval --table2 --seed $seed --trials 300 --config $r/retry.toml \
    --siamese-global $M/global-siamese.safetensors --siamese-local $M/local-siamese.safetensors \
    --siamese-fine $M/local-fine-siamese.safetensors --fine-crop 116 --fine-blend --threads 1 "$@" \
    --out $o --force > $o.log 2>&1
}
table $r/s8-night-realistic 8 --shift realistic --lighting night &
table $r/s8-day-realistic 8 --shift realistic --lighting day
wait
scripts/compare-table2 $base/s8-night-realistic/table2.json $r/s8-night-realistic/table2.json | tee $r/s8-night-realistic-compare.md
scripts/compare-table2 runs/probe29az/s8-day-realistic-off/table2.json $r/s8-day-realistic/table2.json | tee $r/s8-day-realistic-compare.md
python3 - "$r" <<'PY' || { echo "PROBE29BB: part (1) fails; seed 9 not run"; exit 0; }
import json, sys
r = sys.argv[1]
def siam(p):
    return next(m for m in json.load(open(p))['methods'] if m['method'].startswith('Siam'))
ok = True
for new, old in [(f'{r}/s8-night-realistic', 'runs/probe29av/s8-night-realistic'),
                 (f'{r}/s8-day-realistic', 'runs/probe29az/s8-day-realistic-off')]:
    b, a = siam(new + '/table2.json'), siam(old + '/table2.json')
    over = sum(x['at_distractor'] for x in b['results'])
    print(new, b['grasped'], 'vs', a['grasped'], 'diverged', b['diverged'], 'vs', a['diverged'], 'over a distractor', over)
    ok &= over == 0 and b['grasped'] >= a['grasped'] and b['diverged'] <= a['diverged']
sys.exit(0 if ok else 1)
PY
table $r/s9-day 9 --lighting day &
table $r/s9-night 9 --lighting night
wait
for t in s9-day s9-night; do
  scripts/compare-table2 $base/$t/table2.json $r/$t/table2.json | tee $r/$t-compare.md
done
echo PROBE29BB DONE
