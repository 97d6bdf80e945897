"""routh from Python: the Chaplygin beanie's heading control, and the
curvature of Purcell's swimmer as heat maps.

    pip install ./python matplotlib
    python docs/python_example.py [OUTDIR]

Writes OUTDIR/beanie_heading.png and OUTDIR/purcell_curvature.png (OUTDIR
defaults to the current directory). The Python test suite runs this
script headless.
"""

import pathlib
import sys

import matplotlib

matplotlib.use("Agg")  # headless: files only
import matplotlib.pyplot as plt
import numpy as np

import routh

ROOT = pathlib.Path(__file__).resolve().parents[1]
out = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else ".")
out.mkdir(parents=True, exist_ok=True)

# --- The Chaplygin beanie under heading control (thesis Chapter 5) --------
# The joint is driven by phi'' = k*theta (the model's own drive); Lambda
# (Eq. 270) is conserved along the run.
fig, (ax_heading, ax_lambda) = plt.subplots(1, 2, figsize=(10, 3.6))
for k in (0.5, 1.0, 2.0):
    m = routh.load(ROOT / "models" / "chaplygin_beanie_heading_control.model", params={"k": k})
    run = m.simulate(t_end=30.0, samples=601, init={"x'": 1.0, "theta": 0.6})
    ax_heading.plot(run["t"], run["theta"], label=f"k = {k}")
    drift = run["Lambda"] - run["Lambda"][0]
    ax_lambda.plot(run["t"], drift, label=f"k = {k}")
    print(f"k = {k}: final heading {run['theta'][-1]:+.4f} rad, Lambda drift {np.abs(drift).max():.1e}")
ax_heading.set(xlabel="t", ylabel="heading theta (rad)", title="heading under phi'' = k theta")
ax_lambda.set(xlabel="t", ylabel="Lambda(t) - Lambda(0)", title="Eq. 270, conserved")
ax_heading.legend()
fig.tight_layout()
fig.savefig(out / "beanie_heading.png", dpi=120)

# The same law as a Python callable, with the file's drive replaced.
m = routh.load(ROOT / "models" / "chaplygin_beanie.model")
theta = m.state.index("theta")
run = m.simulate(t_end=30.0, inputs={"phi''": lambda t, x: 1.0 * x[theta]}, init={"x'": 1.0, "theta": 0.6})
print(f"callable law: final heading {run['theta'][-1]:+.4f} rad")

# --- Purcell's swimmer: the Stokes connection's curvature -----------------
m = routh.load(ROOT / "models" / "classic" / "purcell_swimmer.model")
n = 61
a = np.linspace(-2.0, 2.0, n)
a1, a2 = np.meshgrid(a, a, indexing="xy")
points = np.column_stack([a1.ravel(), a2.ravel()])
da = m.curvature(points, kind="stokes", pair=(0, 1))  # (n*n, 3): x, y, theta
fig, axes = plt.subplots(1, 3, figsize=(12, 3.8))
for c, (ax, name) in enumerate(zip(axes, ["x", "y", "theta"])):
    z = da[:, c].reshape(n, n)
    lim = np.abs(z).max()
    image = ax.pcolormesh(a1, a2, z, cmap="RdBu_r", vmin=-lim, vmax=lim, shading="auto")
    ax.set(xlabel="a_1", ylabel="a_2", title=f"DA_{name}", aspect="equal")
    fig.colorbar(image, ax=ax, shrink=0.8)
fig.suptitle("Purcell's swimmer: curvature of the Stokes connection")
fig.tight_layout()
fig.savefig(out / "purcell_curvature.png", dpi=120)
print(f"curvature at the origin: {da[(n * n) // 2]}")
