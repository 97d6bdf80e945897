#!/usr/bin/env python3
"""Whole-process timings: the SymPy reference derivation against `routh derive`.

    python3 bench/sympy/compare.py [--runs N] [--sympy-runs K] [--routh BIN] [--generic] [models...]

Run from the repository root. For every model (default: all bundled models,
in a fixed order) it times, as whole processes,

  * `python3 bench/sympy/reference.py MODEL`   best of K (default 3) runs;
  * `BIN derive models/MODEL.model`            best of N (default 40) runs,
                                               output to /dev/null;

and once `python3 -c 'import sympy'` alone, for reference. The SymPy
derivation time inside the process (after `import sympy`) is what
reference.py reports on stderr. The ratio is whole process / whole process;
the strict ratio sets SymPy's derivation alone (its import left out) against
routh's whole process.
"""
import argparse
import os
import platform
import re
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REFERENCE = os.path.join(HERE, "reference.py")

# Deterministic order: the priority order of the task.
ALL_MODELS = [
    "three_link_swimmer",
    "beanie", "chaplygin_beanie", "beanie_nh_a", "beanie_nh_c",
    "chaplygin_beanie_heading_control",
    "beanie_damped_a", "beanie_damped_b", "beanie_damped_c",
    "stokes_car", "car_on_ice", "kinematic_car",
]


def run_timed(cmd, stdout=subprocess.DEVNULL):
    t = time.perf_counter()
    p = subprocess.run(cmd, stdout=stdout, stderr=subprocess.PIPE, text=True)
    dt = time.perf_counter() - t
    if p.returncode != 0:
        raise SystemExit("failed (%d): %s\n%s" % (p.returncode, " ".join(cmd), p.stderr))
    return dt, p.stderr


def best(cmd, runs):
    return min(run_timed(cmd)[0] for _ in range(runs))


def cpu_name():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("models", nargs="*")
    ap.add_argument("--runs", type=int, default=40, help="routh runs per model (best of)")
    ap.add_argument("--sympy-runs", type=int, default=3, help="SymPy runs per model (best of)")
    ap.add_argument("--routh", default="target/release/routh")
    ap.add_argument("--generic", action="store_true", help="time reference.py --generic")
    a = ap.parse_args()
    models = a.models or ALL_MODELS
    for m in models:
        if not os.path.exists("models/%s.model" % m):
            raise SystemExit("models/%s.model not found (run from the repository root)" % m)
    py = sys.executable
    print("machine: %s, %d cores (load average before: %s)" % (
        cpu_name(), os.cpu_count() or 0, " ".join("%.2f" % x for x in os.getloadavg())))
    print("python %s, %s" % (platform.python_version(),
                             subprocess.run([py, "-c", "import sympy; print('sympy', sympy.__version__)"],
                                            capture_output=True, text=True).stdout.strip()))
    imp = best([py, "-c", "import sympy"], max(a.sympy_runs, 3))
    print("python3 -c 'import sympy' alone: %.3f s (best of %d)" % (imp, max(a.sympy_runs, 3)))
    print("routh: %s, best of %d; SymPy: best of %d%s" % (
        a.routh, a.runs, a.sympy_runs, ", --generic" if a.generic else ""))
    print()
    hdr = ("| model | SymPy whole process (s) | SymPy derivation alone (s) "
           "| routh whole process (ms) | ratio | strict ratio |")
    print(hdr)
    print("|---|---:|---:|---:|---:|---:|")
    sys.stdout.flush()
    tot_s = tot_d = tot_r = 0.0
    for m in models:
        cmd = [py, REFERENCE, m] + (["--generic"] if a.generic else [])
        whole, derive = [], []
        for _ in range(a.sympy_runs):
            dt, err = run_timed(cmd)
            whole.append(dt)
            mt = re.search(r"timing: import=([\d.]+) derive=([\d.]+)", err)
            derive.append(float(mt.group(2)) if mt else float("nan"))
        rt = best([a.routh, "derive", "models/%s.model" % m], a.runs)
        s_best, d_best = min(whole), min(derive)
        tot_s += s_best
        tot_d += d_best
        tot_r += rt
        print("| %s | %.2f | %.2f | %.1f | %.0f× | %.0f× |" % (
            m, s_best, d_best, rt * 1e3, s_best / rt, d_best / rt))
        sys.stdout.flush()
    print("| **total** | %.2f | %.2f | %.1f | %.0f× | %.0f× |" % (
        tot_s, tot_d, tot_r * 1e3, tot_s / tot_r, tot_d / tot_r))
    print()
    print("load average after: %s" % " ".join("%.2f" % x for x in os.getloadavg()))


if __name__ == "__main__":
    main()
