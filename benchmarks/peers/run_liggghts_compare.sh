#!/usr/bin/env bash
# Side-by-side run of the issue-3 dense-pack benchmarks: LIGGGHTS 3.8 (Debian package)
# against trackbed's bench_granular (BM_DensePackSpheres/<threads>, BM_DensePackClumps/<threads>),
# then a table of sphere-steps/s and the ratios ours/LIGGGHTS for 1 and 2 threads.
#
# Usage: benchmarks/peers/run_liggghts_compare.sh [BUILD_DIR] [options]
#   BUILD_DIR          trackbed build folder holding bench_granular (default build/release;
#                      relative paths are taken from the repository root; bench_granular is
#                      rebuilt first when the folder is a configured CMake build)
#   --reps N           repetitions of every case, medians reported (default 3)
#   --smoke            tiny runs (LIGGGHTS 300 + 300 steps, TRACKBED_BENCH_SMOKE=1) to check
#                      that everything runs; the figures then mean nothing
#   --liggghts-only    skip bench_granular       --ours-only   skip LIGGGHTS
#   --no-np2           skip the 2-process LIGGGHTS sphere runs
#   --out DIR          where logs, bench JSON and summary.json go (default BUILD_DIR/peers)
# Order: bench_granular (all repetitions), then LIGGGHTS interleaved case by case.
# Cases (benchmarks/peers/liggghts/): in.dense_spheres (9,984 spheres, settle 30,000 steps,
# time 10,000) and in.dense_clumps (1,728 six-sphere clumps, fix multisphere, settle 45,000,
# time 5,000); one run takes about 1 min on this 2-core box. LIGGGHTS-PUBLIC's multisphere is
# serial only, so clumps run on 1 process and the 2-thread clump ratio uses that figure.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/../.." && pwd)
build="build/release"; reps=3; smoke=0; do_lig=1; do_ours=1; do_np2=1; out=""
while (($#)); do
  case "$1" in
    --reps) reps="$2"; shift 2 ;;
    --smoke) smoke=1; shift ;;
    --liggghts-only) do_ours=0; shift ;;
    --ours-only) do_lig=0; shift ;;
    --no-np2) do_np2=0; shift ;;
    --out) out="$2"; shift 2 ;;
    -h|--help) sed -n '2,20p' "${BASH_SOURCE[0]}"; exit 0 ;;
    -*) echo "run_liggghts_compare: unknown option '$1' (see --help)" >&2; exit 2 ;;
    *) build="$1"; shift ;;
  esac
done
[[ "$reps" =~ ^[1-9][0-9]*$ ]] || { echo "run_liggghts_compare: --reps needs a positive integer, got '$reps'" >&2; exit 2; }
[[ "$build" = /* ]] || build="$root/$build"
out=${out:-$build/peers}
PY=/usr/bin/python3

"$root/scripts/install-deps" --peers
command -v liggghts >/dev/null || { echo "run_liggghts_compare: liggghts not on PATH after install-deps" >&2; exit 1; }
mkdir -p "$out"
out=$(cd "$out" && pwd)  # LIGGGHTS runs inside $out/work: every path below is absolute
rm -f "$out"/liggghts_*.log "$out"/liggghts_*.cpu "$out"/bench_granular.json

if ((smoke)); then settle_s=300; timed_s=300; settle_c=300; timed_c=300; else
  settle_s=30000; timed_s=10000; settle_c=45000; timed_c=5000; fi

# One LIGGGHTS run: case, processes, repetition. Runs inside $out/work so that LIGGGHTS's
# log.cite and screen files stay out of the tree; the screen goes to a file, never to
# '-screen none' (LIGGGHTS 3.8 segfaults on some of its unconditional screen prints).
run_liggghts() {
  local case=$1 np=$2 rep=$3 log="$out/liggghts_$1_np$2_r$3.log" vars=()
  local launch=(liggghts)
  if ((np > 1)); then
    # Open MPI refuses root unless told; --bind-to none leaves placement to the kernel,
    # as for our OpenMP threads (the box is shared).
    if [[ $(id -u) -eq 0 ]]; then export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1; fi
    launch=(mpirun -np "$np" --bind-to none liggghts)
  fi
  if [[ $case == spheres ]]; then
    "$PY" "$here/liggghts/make_sphere_lattice.py" "$out/work/spheres.data" >/dev/null
    vars=(-var data "$out/work/spheres.data" -var settle "$settle_s" -var timed "$timed_s")
  else
    vars=(-var settle "$settle_c" -var timed "$timed_c")
  fi
  echo "run_liggghts_compare: LIGGGHTS $case, $np process(es), run $rep/$reps ..."
  rm -f "$log" "${log%.log}.cpu"
  local wrap=()
  # Serial runs also record the CPU seconds of the timed phase (how much of a core
  # LIGGGHTS really got on the shared box): liggghts/cpu_of_timed_phase.py.
  ((np == 1)) && wrap=("$PY" "$here/liggghts/cpu_of_timed_phase.py" "$log" "${log%.log}.cpu"
                       "PEERS settled_coordination" --)
  (cd "$out/work" && "${wrap[@]}" "${launch[@]}" -in "$here/liggghts/in.dense_$case" "${vars[@]}" \
      -log "$log" -screen "$out/work/screen_${case}_np${np}.txt" >/dev/null) ||
    { echo "run_liggghts_compare: LIGGGHTS $case np$np failed; see $log" >&2; exit 1; }
  grep -a "^Loop time" "$log" | tail -1
}

# Ours first: one bench_granular process settles each pack once and times the repetitions;
# the LIGGGHTS repetitions follow (a run cut short still leaves comparable logs).
ours_arg=()
if ((do_ours)); then
  bench="$build/benchmarks/bench_granular"
  if [[ -f "$build/CMakeCache.txt" ]]; then
    cmake --build "$build" --target bench_granular  # a no-op when up to date
  elif [[ ! -x "$bench" ]]; then
    echo "run_liggghts_compare: no bench_granular in $build; configure it first:" >&2
    echo "  cmake -S $root -B $build -G Ninja -DCMAKE_BUILD_TYPE=Release" >&2
    exit 1
  fi
  smoke_env=(); ((smoke)) && smoke_env=(TRACKBED_BENCH_SMOKE=1)
  echo "run_liggghts_compare: bench_granular BM_DensePack, $reps repetition(s) ..."
  env "${smoke_env[@]}" "$bench" --benchmark_filter='BM_DensePack' --benchmark_format=json \
      --benchmark_repetitions="$reps" --benchmark_out="$out/bench_granular.json" \
      --benchmark_out_format=json >/dev/null
  ours_arg=(--ours "$out/bench_granular.json")
fi


if ((do_lig)); then
  mkdir -p "$out/work"
  have_mpi=0; command -v mpirun >/dev/null && have_mpi=1
  if ((do_np2 && !have_mpi)); then echo "run_liggghts_compare: no mpirun: 2-process LIGGGHTS runs skipped"; fi
  # Interleave the cases over the repetitions, so that a burst of load from others on the
  # shared box spreads over all of them instead of one case.
  for ((r = 1; r <= reps; r++)); do
    run_liggghts spheres 1 "$r"
    if ((do_np2 && have_mpi)); then run_liggghts spheres 2 "$r"; fi
    run_liggghts clumps 1 "$r"
  done
fi


"$PY" "$here/liggghts/compare.py" --logs "$out" "${ours_arg[@]}" --summary "$out/summary.json"
