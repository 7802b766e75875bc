#!/usr/bin/python3
"""Prints the side-by-side table of the issue-3 dense-pack benchmarks: LIGGGHTS 3.8 against
trackbed's bench_granular (BM_DensePackSpheres/<threads>, BM_DensePackClumps/<threads>).

Throughput = sphere-steps per second of the timed dense phase. For LIGGGHTS it is
atoms * steps / "Loop time" of the last run in each log (LIGGGHTS's own loop timing); for
trackbed it is the user counter sphere_steps_per_s. Each figure is the median over the
repetitions found (min and max are shown too: the box is shared and noisy).

Usage: compare.py --logs DIR [--ours bench.json] [--summary out.json]
  DIR holds liggghts_<spheres|clumps>_np<P>_r<k>.log written by run_liggghts_compare.sh.
"""
import argparse
import glob
import json
import os
import re
import statistics
import sys

LOOP = re.compile(r"^Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")
COORD = re.compile(r"^PEERS (settled|timed)_coordination ([0-9.eE+-]+)")
LOGNAME = re.compile(r"liggghts_(spheres|clumps)_np(\d+)_r(\d+)\.log$")
OURS = re.compile(r"^BM_DensePack(Spheres|Clumps)/(\d+)")

# Targets of issue 3 (section "Benchmarks").
TARGET_RATIO_1T = 1.5
TARGET_SPEEDUP = 1.8


def parse_liggghts_log(path):
    """Returns the timed-phase figures of one LIGGGHTS log, or raises with what is missing."""
    loops, coord = [], {}
    with open(path, errors="replace") as f:
        for line in f:
            m = LOOP.match(line)
            if m:
                loops.append((float(m[1]), int(m[2]), int(m[3]), int(m[4])))
            m = COORD.match(line)
            if m:
                coord[m[1]] = float(m[2])
    if len(loops) < 2 or "timed" not in coord:
        raise ValueError(f"{path}: no finished timed run (need two 'Loop time' lines and "
                         "'PEERS timed_coordination'); read the log's end for LIGGGHTS's error")
    seconds, procs, steps, atoms = loops[-1]
    cpu = None
    cpu_file = path[: -len(".log")] + ".cpu"  # from cpu_of_timed_phase.py (serial runs)
    if os.path.exists(cpu_file):
        with open(cpu_file) as f:
            cpu = float(f.read())
    return {"procs": procs, "steps": steps, "atoms": atoms, "loop_s": seconds, "cpu_s": cpu,
            "sphere_steps_per_s": atoms * steps / seconds,
            "coordination_start": coord.get("settled"), "coordination_end": coord["timed"]}


def collect_liggghts(logdir):
    """{(case, procs): [run, ...]} from every liggghts_*.log in logdir."""
    runs = {}
    for path in sorted(glob.glob(os.path.join(logdir, "liggghts_*.log"))):
        m = LOGNAME.search(path)
        if not m:
            continue
        try:
            runs.setdefault((m[1], int(m[2])), []).append(parse_liggghts_log(path))
        except ValueError as e:  # a run cut short (or failed): say so, use the others
            print(f"compare.py: skipped {e}", file=sys.stderr)
    return runs


def collect_ours(path):
    """{(case, threads): [sphere_steps_per_s, ...]} from a Google Benchmark JSON file."""
    with open(path) as f:
        data = json.load(f)
    runs = {}
    for b in data.get("benchmarks", []):
        if b.get("run_type", "iteration") != "iteration":
            continue  # aggregates (mean/median/stddev): we take our own median of the runs
        m = OURS.match(b.get("run_name", b["name"]))
        if not m:
            continue
        if "sphere_steps_per_s" not in b:
            raise ValueError(f"{path}: {b['name']} has no user counter sphere_steps_per_s")
        key = (m[1].lower(), int(m[2]))
        runs.setdefault(key, []).append(float(b["sphere_steps_per_s"]))
        if "contacts_per_sphere" in b:
            CONTACTS.setdefault(key, []).append(float(b["contacts_per_sphere"]))
        if "sphere_steps_per_cpu_s" in b:
            OURS_CPU.setdefault(key, []).append(float(b["sphere_steps_per_cpu_s"]))
    return runs, data.get("context", {})


# contacts_per_sphere counters of our runs (contacts counted once, walls included).
CONTACTS = {}
# sphere_steps_per_cpu_s counters of our runs (process CPU time of the timed phase).
OURS_CPU = {}


def med(values):
    return statistics.median(values) if values else None


def fmt(x, spec=".3e"):
    return "-" if x is None else format(x, spec)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--logs", required=True, help="folder with the LIGGGHTS logs")
    p.add_argument("--ours", help="bench_granular --benchmark_format=json output")
    p.add_argument("--summary", help="write the table as JSON here")
    a = p.parse_args()

    lig = collect_liggghts(a.logs)
    ours, context = collect_ours(a.ours) if a.ours else ({}, {})
    if not lig and not ours:
        sys.exit(f"compare.py: nothing to compare: no liggghts_*.log in {a.logs} and no --ours")

    rows = []
    print("\nDense-pack throughput, sphere-steps/s of the timed phase (median [min..max] of n runs)")
    print(f"{'case':8} {'thr':>3}  {'LIGGGHTS':>34}  {'trackbed':>34}  {'ours/LIG':>8}")
    for case in ("spheres", "clumps"):
        for threads in (1, 2):
            # fix multisphere is serial in LIGGGHTS-PUBLIC (its manual: no parallel
            # computation), so the clumps' 2-thread row compares with its 1-process figure.
            ref_procs = threads if case == "spheres" else 1
            lruns = lig.get((case, ref_procs), [])
            lv = [r["sphere_steps_per_s"] for r in lruns]
            ov = ours.get((case, threads), [])
            lm, om = med(lv), med(ov)
            ratio = om / lm if (lm and om) else None

            def cell(v):
                if not v:
                    return "-"
                return f"{med(v):.3e} [{min(v):.2e}..{max(v):.2e}] n={len(v)}"

            tag = f"np{ref_procs}"
            print(f"{case:8} {threads:>3}  {cell(lv) + ' ' + tag:>34}  {cell(ov):>34}  "
                  f"{fmt(ratio, '.2f'):>8}")
            rows.append({"case": case, "threads": threads, "liggghts_procs": ref_procs,
                         "liggghts": lv, "liggghts_median": lm,
                         "liggghts_core_share": [r["cpu_s"] / r["loop_s"] for r in lruns
                                                 if r["cpu_s"]], "ours": ov, "ours_median": om,
                         "ratio": ratio,
                         "liggghts_coordination_end":
                             med([r["coordination_end"] for r in lruns]) if lruns else None,
                         "liggghts_coordination_start":
                             med([r["coordination_start"] for r in lruns
                                  if r["coordination_start"] is not None]) if lruns else None})

    print("\nThe packs: LIGGGHTS coordination Z (sphere-sphere contacts counted at both spheres,")
    print("walls excluded) at start -> end of the timed phase, and Z/2; trackbed's counter")
    print("contacts_per_sphere (every contact counted once, wall contacts included) at the end:")
    for r in rows:
        key = (r["case"], r["threads"])
        lig_ok = r["liggghts_coordination_end"] is not None and r["threads"] == r["liggghts_procs"]
        if not lig_ok and key not in CONTACTS:
            continue
        line = f"  {r['case']:8} {r['threads']}T:"
        if lig_ok:
            line += (f" LIGGGHTS np{r['liggghts_procs']} Z {fmt(r['liggghts_coordination_start'], '.2f')}"
                     f" -> {fmt(r['liggghts_coordination_end'], '.2f')} (Z/2 "
                     f"{fmt(r['liggghts_coordination_end'] / 2, '.2f')})")
        if key in CONTACTS:
            line += f"   trackbed {fmt(med(CONTACTS[key]), '.2f')}"
        print(line)

    print("\nLIGGGHTS share of a core in the timed phase (CPU s / loop s; < 1: it waited for a core):")
    for case in ("spheres", "clumps"):
        shares = [r["cpu_s"] / r["loop_s"] for r in lig.get((case, 1), []) if r["cpu_s"]]
        if shares:
            print(f"  {case:8} np1: median {med(shares):.2f} [{min(shares):.2f}..{max(shares):.2f}]")

    # Per CPU-second (both serial): robust against waiting for a core on a shared box,
    # though CPU time also grows under load (shared caches).
    print("\nPer CPU-second of the timed phase, 1 thread / 1 process (sphere-steps per CPU-s):")
    for case in ("spheres", "clumps"):
        lc = [r["atoms"] * r["steps"] / r["cpu_s"] for r in lig.get((case, 1), []) if r["cpu_s"]]
        oc = OURS_CPU.get((case, 1), [])
        ratio = med(oc) / med(lc) if (lc and oc) else None
        print(f"  {case:8} LIGGGHTS {fmt(med(lc))}   trackbed {fmt(med(oc))}   "
              f"ours/LIG {fmt(ratio, '.2f')}")

    print("\nTargets (issue 3): ours/LIGGGHTS >= 1.5 on 1 thread; ours 1 -> 2 threads >= 1.8x")
    verdict = {}
    for case in ("spheres", "clumps"):
        r1 = next(r for r in rows if r["case"] == case and r["threads"] == 1)
        r2 = next(r for r in rows if r["case"] == case and r["threads"] == 2)
        speed = r2["ours_median"] / r1["ours_median"] if (r1["ours_median"] and r2["ours_median"]) else None
        lspeed = (r2["liggghts_median"] / r1["liggghts_median"]
                  if case == "spheres" and r1["liggghts_median"] and r2["liggghts_median"] else None)
        ok_ratio = None if r1["ratio"] is None else r1["ratio"] >= TARGET_RATIO_1T
        ok_speed = None if speed is None else speed >= TARGET_SPEEDUP
        verdict[case] = {"ratio_1t": r1["ratio"], "ours_speedup": speed,
                         "liggghts_speedup": lspeed, "ratio_ok": ok_ratio, "speedup_ok": ok_speed}

        def word(ok):
            return "n/a" if ok is None else ("met" if ok else "MISSED")

        print(f"  {case:8} ratio 1T {fmt(r1['ratio'], '.2f')} ({word(ok_ratio)}; "
              f"{fmt(r1['ratio'] / TARGET_RATIO_1T if r1['ratio'] else None, '.0%')} of target)   "
              f"speed-up ours {fmt(speed, '.2f')}x ({word(ok_speed)})"
              + (f"   LIGGGHTS np1->np2 {lspeed:.2f}x" if lspeed else ""))
    if context:
        print(f"\ntrackbed run: {context.get('date', '?')} on {context.get('host_name', '?')}, "
              f"{context.get('num_cpus', '?')} CPUs (Google Benchmark library itself built as {context.get('library_build_type', '?')})")
    if a.summary:
        with open(a.summary, "w") as f:
            json.dump({"rows": rows, "targets": verdict, "context": context}, f, indent=1)
        print(f"summary written to {a.summary}")


if __name__ == "__main__":
    main()
