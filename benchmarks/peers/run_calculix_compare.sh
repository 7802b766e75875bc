#!/usr/bin/env bash
# Side by side with CalculiX 2.20 (issue 4): the reference substructure mesh
# (1,280 hex20 / 6,677 nodes, linear elastic, roller BCs, 50 kPa on the crest)
# solved by trackbed and by `ccx` from the same mesh exported as .inp.
# Prints both wall times, the ratios against the targets (linear static
# <= 1/3 of CalculiX, one Newmark step with the reused factorisation <= 1/20 of
# a CalculiX dynamic increment) and checks that the displacements agree.
# Usage: benchmarks/peers/run_calculix_compare.sh [BUILD_DIR]
# Env: OMP_NUM_THREADS (default 1, both codes), REPS (default 3),
#      WORK (default BUILD_DIR/calculix_case).
# Needs: scripts/install-deps --peers (calculix-ccx), python3.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
build=${1:-$root/build/calculix-peer}
work=${WORK:-$build/calculix_case}
command -v ccx >/dev/null || { echo "ccx not found: run scripts/install-deps --peers" >&2; exit 1; }
if [[ ! -f $build/CMakeCache.txt ]]; then
  cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
fi
cmake --build "$build" --target bench_continuum >/dev/null
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
exec python3 "$root/benchmarks/peers/calculix/compare.py" "$build/benchmarks/bench_continuum" \
  "$work" "${REPS:-3}"
