"""Inputs as expressions, numbers and Python callables; initial conditions
as the command line takes them."""

import numpy as np
import pytest

import routh
from conftest import ROOT

BEANIE = ROOT / "models" / "chaplygin_beanie.model"


def test_a_callable_drives_as_the_same_law_written_as_an_expression():
    m = routh.load(BEANIE)
    written = m.simulate(t_end=5.0, inputs={"phi'": "cos(2*t)"}, init={"x'": 1.0})
    called = m.simulate(t_end=5.0, inputs={"phi'": lambda t: np.cos(2 * t)}, init={"x'": 1.0})
    assert written.columns == called.columns
    # The same trajectory, to the rounding of differently arranged
    # arithmetic (the written law is folded into the right-hand side).
    np.testing.assert_allclose(called.table, written.table, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(called["phi'"], np.cos(2 * called["t"]), atol=1e-12)


def test_a_feedback_callable_sees_the_state():
    m = routh.load(BEANIE)
    theta = m.state.index("theta")
    seen = []

    def law(t, x):
        seen.append(x.shape)
        return -0.8 * x[theta]

    fed = m.simulate(t_end=4.0, inputs={"phi''": law}, init={"x'": 1.0, "theta'": 0.5})
    written = m.simulate(t_end=4.0, inputs={"phi''": "-0.8*theta"}, init={"x'": 1.0, "theta'": 0.5})
    np.testing.assert_allclose(fed.table, written.table, rtol=1e-9, atol=1e-9)
    # The law sees the state as simulated: the acceleration drive adds phi'.
    assert fed.state == m.state + ["phi'"]
    assert seen and all(s == (len(fed.state),) for s in seen)


def test_numbers_and_momenta_and_notes():
    m = routh.load(BEANIE)
    run = m.simulate(t_end=1.0, samples=11, inputs={"phi'": 0.5}, init={"p_1": 2.0})
    np.testing.assert_allclose(run["phi'"], 0.5)
    assert run["p_1"][0] == 2.0
    # x' follows from the momentum (p_1 = m ξ_x), y' from the constraint.
    assert run["x'"][0] == pytest.approx(2.0)
    plain = m.simulate(t_end=1.0, samples=3, init={"x'": 1.0})
    assert any("from the constraints" in n for n in plain.notes)
    assert any("theta' is free" in n for n in plain.notes)
    assert any("u_phi not given" in n for n in plain.notes)
    assert plain.stats["steps"] > 0 and plain.stats["stopped"] is None


def test_solvers_and_options():
    m = routh.load(BEANIE)
    runs = [m.simulate(t_end=2.0, samples=5, init={"x'": 1.0}, inputs={"phi'": "sin(t)"}, solver=s) for s in ("dopri5", "rodas4", "rk4")]
    for r in runs[1:]:
        np.testing.assert_allclose(r.table, runs[0].table, rtol=1e-5, atol=1e-6)
    fine = m.simulate(t_end=2.0, samples=5, init={"x'": 1.0}, inputs={"phi'": "sin(t)"}, solver="rk4", step=1e-3)
    np.testing.assert_allclose(fine.table, runs[0].table, rtol=1e-8, atol=1e-9)


def test_names_and_values():
    m = routh.load(BEANIE, params={"m": 2.0})
    assert (m.name, m.group, m.shape) == ("chaplygin_beanie", "SE2", ["phi"])
    assert m.coordinates == ["x", "y", "theta", "phi"]
    assert m.state == ["x", "y", "theta", "p_1", "p_2", "phi"]
    assert m.inputs == ["u_phi"]
    assert m.parameters == {"m": 2.0, "l": 0.5, "J_B": 0.2, "J_J": 0.3}
    assert m.case == "general principal bundle"
    # Batches: k states at once, and the shape of one state kept.
    x = np.random.default_rng(3).uniform(-1, 1, (7, 6))
    f = m.rhs(np.zeros(7), x, np.ones((7, 1)))
    assert f.shape == (7, 6)
    np.testing.assert_array_equal(m.rhs(0.0, x[2], [1.0]), f[2])
    assert m.connection(np.zeros((4, 1))).shape == (4, 3, 1)
    a = m.sympy("nonholonomic_connection")
    assert a.shape == (3, 1)


def test_the_shape_metric_is_the_reports():
    # Purcell's swimmer: the dissipation metric along the Stokes connection,
    # from the interpreted tapes, is the number routh derive --at prints.
    m = routh.load(ROOT / "models" / "classic" / "purcell_swimmer.model")
    r = [0.3, -0.2]
    doc = m.derive(at={"a_1": r[0], "a_2": r[1]})
    want = np.array(doc["objects"]["metric"]["stokes"], dtype=float)
    got = m.metric(r, kind="stokes")
    assert got.shape == (2, 2)
    # (The report prints ten significant digits.)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(got, got.T)
    assert np.all(np.linalg.eigvalsh(got) > 0)
    # Batches: (k, shape, shape).
    assert m.metric(np.zeros((3, 2))).shape == (3, 2, 2)
    with pytest.raises(routh.SettingError, match="no mechanical connection"):
        m.metric(r, kind="mechanical")
