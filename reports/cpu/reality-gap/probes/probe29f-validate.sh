#!/usr/bin/env bash
# Probe 29f, the cells left before shipping (validation seed 5, 30 trials per lighting):
# the vanilla pair under texture=0.5 and realistic (candidate and shipped), and the Siamese
# candidate under realistic with the three surface families (the cell cut off on 2026-12-21).
set -euo pipefail
cd /work/main
clf=${CLF:-/tmp/clf/bin/clf} r=runs/probe29f c=models/candidates/surfaces s=models/cpu
run() {  # out spec global local flag
  [[ -f $1/table2.json ]] && return
  $clf eval --table2 --seed 5 --trials 30 $5-global $3 $5-local $4 --shift $2 --out $1 --force > $1.log 2>&1
}
for spec in texture=0.5 realistic; do
  tag=$(echo $spec | tr -d '=,.')
  run $r/evalv-surface-$tag $spec $c/global-vanilla.safetensors $c/local-vanilla.safetensors --vanilla
  run $r/evalv-shipped-$tag $spec $s/global-vanilla.safetensors $s/local-vanilla.safetensors --vanilla
done
spec=realistic,shadows=1,texture=0.3,specular=0.4
run $r/eval-surface-realisticshadows1texture03specular04 $spec $c/global-siamese.safetensors $c/local-siamese.safetensors --siamese
echo VALIDATE DONE
