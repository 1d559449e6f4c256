"""`recede.Mhe` and `recede.Mpc`, the step-by-step objects, against the closed loop they
are built like: fed a run's own inputs, they reproduce that run exactly."""

import numpy as np
import pytest

import recede


def replay_estimator(scenario, run):
    """Feeds a fresh `Mhe` the run's measurements and commanded controls (the ground truth
    during a seeded start-up) and returns it with the estimates it gave."""
    mhe = recede.Mhe(scenario)
    estimates = [mhe.estimate]
    for k in range(1, len(run)):
        if k <= mhe.known_updates:
            mhe.observe_known(run.measurements[k], run.controls[k - 1], run.truth[k])
            estimates.append(mhe.estimate)
        else:
            estimates.append(mhe.update(run.measurements[k], run.controls[k - 1]))
    return mhe, np.array(estimates)


@pytest.mark.parametrize("name", ["seed", "car"])
def test_the_mhe_fed_a_run_reproduces_its_estimates(name):
    scenario = recede.Scenario.builtin(name)
    run = recede.run(scenario, seed=4)
    mhe, estimates = replay_estimator(scenario, run)
    assert mhe.kind == run.estimator == "mhe"
    assert mhe.known_updates == (29 if name == "seed" else 0)
    assert len(run) > mhe.known_updates + 5
    assert np.array_equal(estimates, run.estimate)
    assert mhe.status in ("converged", "acceptable")
    assert mhe.iterations > 0 and not mhe.fallback


def test_an_ekf_scenario_gives_its_ekf():
    text = recede.Scenario.builtin("seed").to_toml().replace('kind = "mhe"', 'kind = "ekf"')
    scenario = recede.Scenario.from_toml(text)
    run = recede.run(scenario, seed=1)
    mhe, estimates = replay_estimator(scenario, run)
    assert mhe.kind == run.estimator == "ekf"
    assert np.array_equal(estimates, run.estimate)
    assert mhe.status == "filtered" and mhe.iterations == 0


def test_mhe_measures_restarts_and_refuses_bad_vectors():
    mhe = recede.Mhe(recede.Scenario.builtin("seed"))
    assert mhe.status is None
    # The seed's sensor: range and bearing from the origin.
    y = mhe.measure([3.0, 4.0, 0.0])
    assert np.allclose(y, [5.0, np.arctan2(4.0, 3.0)], atol=1e-12)
    mhe.start([1.0, 2.0, 0.5])
    assert np.array_equal(mhe.estimate, [1.0, 2.0, 0.5])
    with pytest.raises(recede.ScenarioError, match="u: expected 2 controls, got 3"):
        mhe.update([5.0, 0.0], [0.0, 0.0, 0.0])
    with pytest.raises(recede.ScenarioError, match=r"y\[0\]: must be finite"):
        mhe.update([float("inf"), 0.0], [0.0, 0.0])
    assert np.array_equal(mhe.estimate, [1.0, 2.0, 0.5])


@pytest.mark.parametrize("name", ["tracking", "seed"])
def test_the_mpc_stepped_along_a_run_gives_its_commands(name):
    scenario = recede.Scenario.builtin(name)
    run = recede.run(scenario, seed=2)
    mpc = recede.Mpc(scenario)
    commands = np.array([mpc.step(x, t) for x, t in zip(run.estimate, run.t)])
    assert np.array_equal(commands, run.controls)


def test_the_mpc_plans_to_the_reference_at_its_time():
    scenario = recede.Scenario.builtin("tracking")
    start = recede.run(scenario, seed=0).truth[0]
    now, later = recede.Mpc(scenario), recede.Mpc(scenario)
    assert not np.allclose(now.step(start), later.step(start, t=5.0))
    with pytest.raises(recede.ScenarioError, match="t: must be finite"):
        now.step(start, t=float("nan"))
