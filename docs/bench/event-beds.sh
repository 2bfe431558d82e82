#!/bin/bash
# Two event-driven walton-fitted beds (the paper's bed at kappa 3/4, mu 0.5) whose outputs two
# builds of dem must give byte for byte, all but run ids, wall-clock fields and checkpoints'
# checksums: 6400 spheres (below the engine's prefetching threshold) and 40 000 spheres in
# 100 d x 100 d (above it).
#   usage: event-beds.sh DEM TAG [OUT (default /tmp/event-beds)]; then compare OUT/old-* with
#          OUT/new-* file by file (cmp), e.g. after `event-beds.sh old/dem old; event-beds.sh new/dem new`.
set -euo pipefail
B=$1; T=$2; OUT=${3:-/tmp/event-beds}
common=(--preset paper -q --overwrite --set contact.model=walton-fitted --set contact.kappa=0.75 --set contact.mu=0.5
        --set base.kappa=0.75 --set base.mu=0.5 --set particles.placement=random --set stages.0.until_steady=false
        --set stages.1.dump_every=5000)
"$B" run "${common[@]}" --out "$OUT/$T-6400" --set stages.0.steps=200000 --set stages.1.cycles=5
"$B" run "${common[@]}" --out "$OUT/$T-40000" --set particles.count=40000 --set box.lx=100.0 --set box.ly=100.0 \
    --set stages.0.steps=100000 --set stages.1.cycles=2
