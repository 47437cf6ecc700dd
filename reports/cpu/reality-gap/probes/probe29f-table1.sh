#!/usr/bin/env bash
# Table I on fresh data (seed 2, never trained on) of the shipped networks (the distractor
# stage, never given a Table I) and of the surface-stage candidates, both methods.
set -euo pipefail
cd /work/main
clf=${CLF:-/tmp/clf/bin/clf} c=models/candidates/surfaces s=models/cpu
for view in global local; do
  data=data/cpu/fresh-global; [[ $view == local ]] && data=data/cpu/fresh-local-64k
  out=runs/probe29f/table1-$view
  [[ -f $out/table1.json ]] && continue
  $clf eval --table1 --data $data --model $s/$view-siamese.safetensors --model $c/$view-siamese.safetensors \
    --model $s/$view-vanilla.safetensors --model $c/$view-vanilla.safetensors --out $out > $out.log 2>&1
done
echo TABLE1 DONE
