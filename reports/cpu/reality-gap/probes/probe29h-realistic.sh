#!/usr/bin/env bash
# Probe 29h (validation seed 8): does the surface stage cost `realistic`? Table II under the
# preset, 60 trials per lighting, both pairs, of the shipped networks (the surface stage) and
# of the distractor stage's networks before it (models/cpu at commit 3db7942, with their
# thresholds), trial by trial the same.
set -euo pipefail
cd /work/main
clf=${CLF:-/tmp/clf/bin/clf} r=runs/probe29h
for name in surf d2; do
  m=models/cpu; [[ $name == d2 ]] && m=$r/d2
  out=$r/eval-$name-realistic
  [[ -f $out/table2.json ]] && continue
  $clf eval --table2 --seed 8 --trials 60 --shift realistic \
    --siamese-global $m/global-siamese.safetensors --siamese-local $m/local-siamese.safetensors \
    --vanilla-global $m/global-vanilla.safetensors --vanilla-local $m/local-vanilla.safetensors \
    --out $out --force > $out.log 2>&1
done
echo PROBE29H DONE
