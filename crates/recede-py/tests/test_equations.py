"""Models written as equations from Python: a discrete map (`[model] next = [...]`) runs the
closed loop like the built-in model it writes out, and its bad input is named."""

import pathlib

import numpy as np
import pytest

import recede

DOCS = pathlib.Path(__file__).resolve().parents[3] / "docs" / "scenarios"


def test_the_unicycle_as_a_discrete_map_reproduces_the_seed():
    discrete = recede.Scenario.load(DOCS / "unicycle-discrete.toml")
    assert discrete.state_names == ["px", "py", "theta"]
    assert discrete.control_names == ["v", "omega"]
    ours = recede.run(discrete, seed=0)
    seed = recede.run(recede.Scenario.builtin("seed"), seed=0)
    # The file writes the seed's Euler step as next = [...]: the same loop, same noise.
    assert len(ours) == len(seed) > 10
    assert ours.summary["reached_goal"] is True
    for name in ["truth", "estimate", "controls", "controls_applied", "measurements"]:
        a, b = getattr(ours, name), getattr(seed, name)
        assert a.shape == b.shape
        assert np.max(np.abs(a - b)) <= 1e-9, name


def test_a_discrete_map_steps_in_the_planner():
    discrete = recede.Scenario.load(DOCS / "unicycle-discrete.toml")
    mpc = recede.Mpc(discrete)
    u = mpc.step([0.0, 0.0, 0.0])
    assert mpc.status == "converged"
    # The plan follows the map itself: x+ = x + dt [v cos(theta), v sin(theta), omega].
    states, controls = mpc.predicted_states, mpc.planned_controls
    for k in range(len(controls)):
        x, (v, w) = states[k], controls[k]
        step = x + 0.1 * np.array([v * np.cos(x[2]), v * np.sin(x[2]), w])
        assert np.allclose(states[k + 1], step, atol=1e-9)
    assert np.array_equal(u, controls[0])


def test_bad_discrete_equations_are_named():
    text = (DOCS / "unicycle-discrete.toml").read_text()
    typo = text.replace('"theta + omega*dt"', '"theta + omegaa*dt"')
    with pytest.raises(
        recede.ScenarioError, match=r"model\.next\[2\].*column 9: unknown symbol 'omegaa'"
    ):
        recede.Scenario.from_toml(typo)
    rk4 = text.replace("duration =", 'integrator = "rk4"\nduration =', 1)
    with pytest.raises(recede.ScenarioError, match=r'integrator: is "rk4" but the model is discrete'):
        recede.Scenario.from_toml(rk4)
