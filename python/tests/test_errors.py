"""Bad input: every mistake is an exception that names its cause."""

import numpy as np
import pytest

import routh
from conftest import ROOT

BEANIE = ROOT / "models" / "chaplygin_beanie.model"


def test_a_bad_model_file_is_a_model_error_with_its_place(tmp_path):
    bad = tmp_path / "broken.model"
    bad.write_text("model broken\ngroup SE2 (x, y, theta)\nshape phi\nparam m = 1\nlagrangian = m*(x'^2 + y'^2)/2 + q'^2\n")
    with pytest.raises(routh.ModelError) as caught:
        routh.load(bad)
    e = caught.value
    assert (e.line, e.column) == (5, 34), str(e)
    assert e.file.endswith("broken.model")
    # The message is the rendered diagnostic, with the caret.
    assert "broken.model:5:34" in str(e) and "^" in str(e) and "q" in str(e)
    assert isinstance(e, routh.RouthError)


def test_a_missing_file_is_a_model_error():
    with pytest.raises(routh.ModelError, match="cannot read"):
        routh.load(ROOT / "models" / "no_such.model")


def test_a_reduction_refusal_points_at_the_statement(tmp_path):
    bad = tmp_path / "tilted.model"
    bad.write_text(
        "model tilted\ngroup SE2 (x, y, theta)\nshape phi\nparam m = 1\n"
        "lagrangian = m*(x'^2 + y'^2 + theta'^2 + phi'^2)/2 - m*x\n"
    )
    m = routh.load(bad)
    for use in (m.derive, m.simulate, lambda: m.state):
        with pytest.raises(routh.ModelError) as caught:
            use()
        assert caught.value.line == 5, str(caught.value)


def test_an_unknown_parameter_is_a_setting_error():
    with pytest.raises(routh.SettingError, match="no parameter `mass`.*its parameters: m, l, J_B, J_J"):
        routh.load(BEANIE, params={"mass": 2.0})
    with pytest.raises(ValueError, match="not a finite number"):
        routh.load(BEANIE, params={"m": float("nan")})


def test_bad_initial_conditions_are_setting_errors():
    m = routh.load(BEANIE)
    with pytest.raises(routh.SettingError, match="`z` is not a coordinate"):
        m.simulate(init={"z": 1.0})
    # Sideways slip violates the knife edge.
    with pytest.raises(routh.SettingError, match="violate constraint 1"):
        m.simulate(init={"x'": 0.0, "y'": 1.0, "theta": 0.0})
    with pytest.raises(routh.SettingError, match="init `x'=one`: `one` is not a finite number"):
        m.simulate(init={"x'": "one"})
    with pytest.raises(routh.SettingError):
        m.simulate(samples=0)
    with pytest.raises(routh.SettingError, match="unknown solver"):
        m.simulate(solver="euler")


def test_bad_inputs_are_setting_errors():
    m = routh.load(BEANIE)
    with pytest.raises(routh.SettingError, match="not a shape coordinate"):
        m.simulate(inputs={"theta'": "1"})
    with pytest.raises(routh.SettingError, match="inputs `phi'=q`"):
        m.simulate(inputs={"phi'": "q"})


def test_a_callable_returning_nan_stops_the_run_naming_the_input():
    m = routh.load(BEANIE)
    with pytest.raises(routh.SimulationError, match=r"input `phi'` gave NaN at t = "):
        m.simulate(t_end=2.0, inputs={"phi'": lambda t: np.nan if t > 1.0 else 0.0})


def test_a_callable_that_raises_raises_its_own_exception():
    m = routh.load(BEANIE)

    def law(t):
        raise KeyError("sensor offline")

    with pytest.raises(KeyError, match="sensor offline"):
        m.simulate(inputs={"phi'": law})
    with pytest.raises(TypeError):
        m.simulate(inputs={"phi'": lambda t: "fast"})


def test_evaluation_checks_shapes_and_names():
    m = routh.load(BEANIE)
    with pytest.raises(routh.SettingError, match="x has 3 entries per row; the model's has 6"):
        m.rhs(0.0, np.zeros(3))
    with pytest.raises(routh.SettingError, match="no stokes connection"):
        m.connection([0.1], kind="stokes")
    with pytest.raises(routh.SettingError, match="unknown connection"):
        m.connection([0.1], kind="magnetic")
    with pytest.raises(routh.SettingError, match="two different shape coordinates"):
        m.curvature([0.1], pair=(0, 1))
    with pytest.raises(routh.SettingError, match="no object `inertia`"):
        m.sympy("inertia")
    with pytest.raises(routh.SettingError, match="has no viscosity tensor"):
        m.sympy("viscosity_tensor")
    with pytest.raises(routh.SettingError, match="neither a shape coordinate nor a parameter"):
        m.derive(at={"q": 1.0})
