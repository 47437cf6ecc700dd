#!/usr/bin/env bash
# After probe 29ap's rule failed (a measurement, no rule): the same fine stage on validation
# seed 9 unshifted (600), beside the shipped pair on the same binary, to count how many of
# seed 9's stops between two cubes (17 of its 22 non-grasps in probe 29ad) the 96 px fine crop
# removes and how many trials it loses to the rest 3 cm off along the line of sight.
set -euo pipefail
cd /work/main
clf=${CLF:-target/release/clf} r=runs/probe29ap
G=models/cpu/global-siamese.safetensors L=models/cpu/local-siamese.safetensors F=$r/fine96-f16.safetensors
run() {
  local tag=$1; shift
  [[ -f $r/$tag/table2.json ]] || $clf eval --table2 --seed 9 --trials 300 "$@" --threads 1 \
    --siamese-global $G --siamese-local $L --out $r/$tag > $r/$tag.log 2>&1
}
run s9-shipped & a=$!
run s9-fine --siamese-fine $F --fine-crop 96 & b=$!
wait $a; wait $b
echo PROBE29AP-SEED9 DONE
