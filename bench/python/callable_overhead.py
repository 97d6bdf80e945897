"""What a Python callable input costs per call, against the same law
written as an expression (compiled into the right-hand side).

    pip install ./python
    python bench/python/callable_overhead.py

The same run (Chaplygin beanie, phi' = cos(2t), DOPRI5, t = 0..200) three
ways; the overhead per call is the extra time over the right-hand side
evaluations of the run. Best of fifteen of each, measured in one process
(the machine is shared: single runs vary by 2x).
"""

import pathlib
import time

import numpy as np

import routh

ROOT = pathlib.Path(__file__).resolve().parents[2]
m = routh.load(ROOT / "models" / "chaplygin_beanie.model")
theta = m.state.index("theta")
laws = {
    "expression": "cos(2*t)",
    "f(t)": lambda t: np.cos(2.0 * t),
    "f(t, x)": lambda t, x: np.cos(2.0 * t) + 0.0 * x[theta],
}


def best(law, t_end=200.0, repeats=15):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run = m.simulate(t_end=t_end, samples=201, inputs={"phi'": law}, init={"x'": 1.0})
        times.append(time.perf_counter() - start)
    return min(times), run.stats["rhs_evals"]


# Every run first checks and compiles the model with its inputs: the fixed
# cost, measured on a run of a few steps.
fixed, few = best(laws["expression"], t_end=1e-3)
base, evals = best(laws["expression"])
print(f"fixed cost (check, reduce, compile the tapes): {fixed * 1e3:.1f} ms ({few} right-hand sides)")
print(f"expression law: {base * 1e3:.1f} ms, {evals} right-hand sides: {(base - fixed) / (evals - few) * 1e9:.0f} ns each, integration included")
for name in ("f(t)", "f(t, x)"):
    t, n = best(laws[name])
    print(f"{name:>8}: {t * 1e3:.1f} ms, {n} right-hand sides: {(t - base) / n * 1e6:.2f} µs more per call")
