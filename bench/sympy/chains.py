"""SymPy baseline for the n-link chains of `routh new chain`: the time SymPy
takes to derive the locked inertia, the mechanical (or Stokes) connection
A = M⁻¹ B in closed form with `cancel`, and its curvature
DA = ∂_i A_j − ∂_j A_i − [A_i, A_j] with `cancel` — the objects a geometric
locomotion study starts from — against the whole `routh derive` process.

    python3 bench/sympy/chains.py --routh target/release/routh [--max 5] [--timeout 600]

Each SymPy run is a separate process with a time limit; a run past it is
reported as such. The chains are `reference.py`'s `m_chain` (unit links,
the frame on the middle link), term for term what routh writes.
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def sympy_objects(n, physics, numeric=False):
    sys.path.insert(0, HERE)
    import sympy as sp
    import reference as ref

    t0 = time.perf_counter()
    M = ref.m_chain(n, physics)
    S = M.sym
    xi = [sp.Symbol("xi_" + c, real=True) for c in M.gnames]
    rd = [S[c + "'"] for c in M.snames]
    body = {S["x"]: 0, S["y"]: 0, S["theta"]: 0}
    # Body velocities at g = e: x' = xi_x, y' = xi_y, theta' = xi_theta.
    vel = {S["x'"]: xi[0], S["y'"]: xi[1], S["theta'"]: xi[2]}
    f = M.rayleigh if physics == "rft" else M.lagrangian
    f = f.subs(vel).subs(body)
    if numeric:
        # Parameters at their defaults: SymPy's cancel then works over ℚ.
        f = f.subs({S[k]: sp.nsimplify(v) for k, v in M.param_defaults.items()})
    f = sp.expand(f)
    Mm = sp.Matrix(3, 3, lambda i, j: sp.expand(sp.diff(f, xi[i], xi[j])))
    B = sp.Matrix(3, len(rd), lambda i, j: sp.expand(sp.diff(f, xi[i], rd[j])))
    A = (Mm.inv(method="ADJ") * B).applyfunc(sp.cancel)
    r = [S[c] for c in M.snames]
    DA = []
    for i in range(len(r)):
        for j in range(i + 1, len(r)):
            ai, aj = A[:, i], A[:, j]
            br = [ai[1] * aj[2] - ai[2] * aj[1], ai[2] * aj[0] - ai[0] * aj[2], 0]
            DA.append([sp.cancel(sp.diff(aj[k], r[i]) - sp.diff(ai[k], r[j]) - br[k]) for k in range(3)])
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--routh", default="target/release/routh")
    ap.add_argument("--max", type=int, default=5)
    ap.add_argument("--timeout", type=float, default=600)
    ap.add_argument("--physics", default="inertial,rft,ellipse")
    ap.add_argument("--numeric", action="store_true",
                    help="SymPy with the parameters at their defaults (routh keeps them symbolic)")
    ap.add_argument("--one", nargs=2, metavar=("N", "PHYSICS"), help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.one:
        print("%.4f" % sympy_objects(int(a.one[0]), a.one[1], a.numeric))
        return
    what = "numeric parameters" if a.numeric else "symbolic parameters"
    print("| links | physics | SymPy (A, DA by cancel; %s) | routh derive (whole process) | ratio |" % what)
    print("|---|---|---|---|---|")
    tmp = tempfile.mkdtemp()
    for physics in a.physics.split(","):
        for n in range(3, a.max + 1):
            model = os.path.join(tmp, "chain%d_%s.model" % (n, physics))
            subprocess.run([a.routh, "new", "chain", "--links", str(n), "--physics", physics, "--out", tmp],
                           check=True, capture_output=True)
            t = time.perf_counter()
            subprocess.run([a.routh, "derive", model], check=True, capture_output=True)
            t_routh = time.perf_counter() - t
            try:
                extra = ["--numeric"] if a.numeric else []
                out = subprocess.run([sys.executable, __file__, "--one", str(n), physics] + extra,
                                     check=True, capture_output=True, text=True, timeout=a.timeout)
                t_sympy = float(out.stdout.strip().splitlines()[-1])
                cell, ratio = "%.2f s" % t_sympy, "%.0f×" % (t_sympy / t_routh)
            except subprocess.TimeoutExpired:
                cell, ratio = "> %.0f s" % a.timeout, "> %.0f×" % (a.timeout / t_routh)
            print("| %d | %s | %s | %.1f ms | %s |" % (n, physics, cell, t_routh * 1e3, ratio), flush=True)


if __name__ == "__main__":
    main()
