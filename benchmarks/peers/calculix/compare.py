"""Side-by-side timing of trackbed and CalculiX on the reference substructure
case (benchmarks/continuum/calculix_case_bench.cpp); run by
benchmarks/peers/run_calculix_compare.sh, which builds bench_continuum.
Usage: compare.py BENCH_CONTINUUM WORK_DIR REPETITIONS
Environment: OMP_NUM_THREADS (both codes; CalculiX's SPOOLES gets the same
count through CCX_NPROC_EQUATION_SOLVER)."""
import json
import os
import resource
import statistics
import subprocess
import sys
import time

bench, work, reps = sys.argv[1], sys.argv[2], int(sys.argv[3])
here = os.path.dirname(os.path.abspath(__file__))
os.makedirs(work, exist_ok=True)
env = dict(os.environ)
threads = env.setdefault("OMP_NUM_THREADS", "1")
env["CCX_NPROC_EQUATION_SOLVER"] = threads
env["TRACKBED_CALCULIX_CASE_DIR"] = work

# Ours (Google Benchmark medians; also writes the decks and our displacements).
out = subprocess.run(
    [bench, "--benchmark_filter=^CalculixCase", "--benchmark_repetitions=%d" % reps,
     "--benchmark_format=json"],
    env=env, check=True, capture_output=True, text=True).stdout
runs = {}
for b in json.loads(out)["benchmarks"]:
    if b.get("run_type", "iteration") == "iteration":
        scale = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}[b["time_unit"]]
        runs.setdefault(b.get("run_name", b["name"]), []).append(
            (b["real_time"] * scale, b["cpu_time"] * scale))
ours = {name: statistics.median(w for w, _ in t) for name, t in runs.items()}
ours_cpu = {name: statistics.median(c for _, c in t) for name, t in runs.items()}

# CalculiX 2.20 wall times (whole runs: input, assembly, SPOOLES, output).
# CPU time (user + system of the child) is reported too: on a shared, loaded
# machine it is the steadier measure.
def ccx_time(deck):
    times, cpus = [], []
    for _ in range(reps):
        u0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        r = subprocess.run(["ccx", "-i", deck], cwd=work, env=env, capture_output=True, text=True)
        times.append(time.perf_counter() - t0)
        u1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(u1.ru_utime - u0.ru_utime + u1.ru_stime - u0.ru_stime)
        if r.returncode != 0 or "*ERROR" in r.stdout:
            sys.exit("ccx failed on %s.inp:\n%s" % (deck, r.stdout[-2000:]))
    return statistics.median(times), statistics.median(cpus)

(ccx_static, ccx_static_cpu) = ccx_time("static")
(ccx_short, ccx_short_cpu), (ccx_long, ccx_long_cpu) = ccx_time("dynamic_5"), ccx_time("dynamic_25")
ccx_increment = (ccx_long - ccx_short) / 20.0
ccx_increment_cpu = (ccx_long_cpu - ccx_short_cpu) / 20.0

ok = True
for deck, mine in (("static", "ours_static_u.txt"), ("dynamic_25", "ours_dynamic_u.txt")):
    r = subprocess.run([sys.executable, os.path.join(here, "compare_displacements.py"),
                        os.path.join(work, deck + ".dat"), os.path.join(work, mine), "1e-5"])
    ok = ok and r.returncode == 0

s_ours, d_ours = ours["CalculixCase_LinearStatic"], ours["CalculixCase_NewmarkStep"]
print("threads: %s, repetitions: %d (medians)" % (threads, reps))
print("%-44s %12s %12s %10s %8s" % ("", "trackbed", "CalculiX", "ratio", "target"))
print("%-44s %11.3fs %11.3fs %10.4f %8s %s" % (
    "linear static (set-up, assembly, factor, solve)", s_ours, ccx_static, s_ours / ccx_static,
    "<= 1/3", "met" if s_ours <= ccx_static / 3 else "MISSED"))
print("%-44s %11.4fs %11.3fs %10.4f %8s %s" % (
    "one linear Newmark step / dynamic increment", d_ours, ccx_increment, d_ours / ccx_increment,
    "<= 1/20", "met" if d_ours <= ccx_increment / 20 else "MISSED"))
s_cpu, d_cpu = ours_cpu["CalculixCase_LinearStatic"], ours_cpu["CalculixCase_NewmarkStep"]
print("%-44s %11.3fs %11.3fs %10.4f   (CPU time)" % (
    "linear static, CPU", s_cpu, ccx_static_cpu, s_cpu / ccx_static_cpu))
print("%-44s %11.4fs %11.3fs %10.4f   (CPU time)" % (
    "Newmark step / dynamic increment, CPU", d_cpu, ccx_increment_cpu, d_cpu / ccx_increment_cpu))
print("CalculiX dynamic: %.3fs for 5 increments, %.3fs for 25 -> %.3fs per increment (wall)"
      % (ccx_short, ccx_long, ccx_increment))
print("displacements agree" if ok else "DISPLACEMENTS DISAGREE")
sys.exit(0 if ok else 1)
