"""The Python package against the Rust crates' own behaviour: the same runs, files and
messages as the command line, and physical invariants of the closed loop."""

import csv
import json
import math

import numpy as np
import pytest

import recede


@pytest.fixture(scope="module")
def seed_scenario():
    return recede.Scenario.builtin("seed")


@pytest.fixture(scope="module")
def seed_run(seed_scenario):
    return recede.run(seed_scenario, seed=0)


def test_builtin_names_and_unknown_name():
    names = recede.Scenario.names()
    assert {"seed", "workshop", "tracking", "obstacle"} <= set(names)
    with pytest.raises(recede.ScenarioError, match='unknown scenario "nope"'):
        recede.Scenario.builtin("nope")


def test_the_seed_run_reaches_the_goal(seed_run):
    s = seed_run.summary
    assert s["reached_goal"] is True
    assert s["steps"] == len(seed_run) > 0
    # The stop rule: the final estimate within the goal tolerance of [3.5, 3.5, 0].
    assert s["final_estimate_distance"] <= 0.005
    assert np.allclose(seed_run.estimate[-1, :2], [3.5, 3.5], atol=0.05)


def test_arrays_are_named_and_shaped(seed_run):
    k = len(seed_run)
    assert seed_run.state_names == ["px", "py", "theta"]
    assert seed_run.control_names == ["v", "omega"]
    assert seed_run.output_names == ["range", "bearing"]
    assert seed_run.estimator == "mhe"
    assert seed_run.t.shape == (k,)
    for name in ["truth", "estimate", "reference"]:
        assert getattr(seed_run, name).shape == (k, 3), name
    for name in ["measurements", "measurements_clean"]:
        assert getattr(seed_run, name).shape == (k, 2), name
    for name in ["controls", "controls_applied"]:
        assert getattr(seed_run, name).shape == (k, 2), name
    assert np.allclose(np.diff(seed_run.t), 0.1)


def test_invariants_of_the_loop(seed_run):
    # Commanded controls respect the MPC's bounds; the applied ones differ by the noise.
    u = seed_run.controls
    assert np.all(np.abs(u[:, 0]) <= 0.6 + 1e-9)
    assert np.all(np.abs(u[:, 1]) <= math.pi / 4 + 1e-9)
    assert not np.array_equal(u, seed_run.controls_applied)
    # The clean measurement is the range of the ground truth from the origin.
    x = seed_run.truth
    y = seed_run.measurements_clean
    assert np.allclose(y[:, 0], np.hypot(x[:, 0], x[:, 1]), atol=1e-12)
    # The estimate tracks the truth to the scale of the sensor noise.
    err = seed_run.estimate[:, :2] - x[:, :2]
    assert np.sqrt(np.mean(err**2)) < 0.05


def test_runs_are_reproducible_bit_for_bit(seed_scenario, seed_run):
    again = recede.run(seed_scenario, seed=0)
    assert np.array_equal(again.truth, seed_run.truth)
    assert np.array_equal(again.estimate, seed_run.estimate)
    other = recede.run(seed_scenario, seed=1)
    assert not np.array_equal(other.truth, seed_run.truth)


def test_save_writes_the_run_folder_and_replays(tmp_path, seed_scenario, seed_run):
    folder = tmp_path / "seed0"
    written = seed_run.save(folder, plots=False, timing=False)
    assert written == str(folder)
    for name in ["steps.csv", "summary.json", "noise.csv", "scenario.toml"]:
        assert (folder / name).is_file(), name
    with open(folder / "steps.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(seed_run)
    truth = np.array(
        [[float(r[f"truth_{n}"]) for n in seed_run.state_names] for r in rows]
    )
    assert np.array_equal(truth, seed_run.truth)
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["summary"]["steps"] == seed_run.summary["steps"]
    assert (folder / "noise.csv").read_text() == seed_run.noise_csv()
    # Replaying the recorded noise gives the same run.
    replay = recede.run(seed_scenario, noise=folder / "noise.csv")
    assert np.array_equal(replay.truth, seed_run.truth)


def test_save_never_replaces_what_recede_did_not_write(tmp_path, seed_run):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    with pytest.raises(recede.ScenarioError):
        seed_run.save(mine, force=True, plots=False)
    assert (mine / "notes.txt").read_text() == "keep me"


def test_scenario_from_text_and_file(tmp_path, seed_scenario):
    text = seed_scenario.to_toml()
    assert recede.Scenario.from_toml(text).name == "seed"
    path = tmp_path / "mine.toml"
    path.write_text(text.replace('name = "seed"', 'name = "mine"'))
    assert recede.Scenario.load(path).name == "mine"
    assert recede.Scenario.load(str(path)).dt == pytest.approx(0.1)


def test_bad_scenarios_raise_the_command_lines_messages(tmp_path, seed_scenario):
    text = seed_scenario.to_toml()
    with pytest.raises(recede.ScenarioError, match="horizon"):
        recede.Scenario.from_toml(text.replace("horizon = 30", "horizon = 0", 1))
    with pytest.raises(recede.ScenarioError, match="start"):
        recede.Scenario.from_toml(
            text.replace("start = [0.0, 0.0, 0.0]", "start = [0.0, 0.0, 0.0, 0.0]")
        )
    with pytest.raises(recede.ScenarioError, match="cannot read"):
        recede.Scenario.load(tmp_path / "missing.toml")


def test_mpc_step_by_step(seed_scenario):
    mpc = recede.Mpc(seed_scenario)
    assert mpc.status is None
    u = mpc.step([0.0, 0.0, 0.0])
    assert u.shape == (2,)
    assert mpc.status in ("converged", "acceptable")
    assert not mpc.fallback
    states = mpc.predicted_states
    assert states.shape[1] == 3
    assert np.allclose(states[0], [0.0, 0.0, 0.0])
    assert mpc.planned_controls.shape == (states.shape[0] - 1, 2)
    # The plan heads for the goal [3.5, 3.5].
    assert states[-1, 0] > 0.5 and states[-1, 1] > 0.5
    with pytest.raises(recede.ScenarioError, match="expected 3 states"):
        mpc.step([0.0, 0.0])
    with pytest.raises(recede.ScenarioError, match="finite"):
        mpc.step([0.0, float("nan"), 0.0])


def test_montecarlo_outcomes_are_the_single_runs(seed_scenario):
    mc = recede.montecarlo(seed_scenario, runs=3, jobs=2, first_seed=10)
    runs = mc["runs"]
    assert [r["seed"] for r in runs] == [10, 11, 12]
    assert all(r["error"] is None for r in runs)
    # Each seed's outcome is exactly the single run of that seed.
    single = recede.run(seed_scenario, seed=11)
    assert runs[1]["summary"]["steps"] == single.summary["steps"]
    assert (
        runs[1]["summary"]["final_truth_distance"]
        == single.summary["final_truth_distance"]
    )
    assert mc["summary"] is not None
    with pytest.raises(recede.ScenarioError, match="runs"):
        recede.montecarlo(seed_scenario, runs=0)
    with pytest.raises(recede.ScenarioError, match="first_seed"):
        recede.montecarlo(seed_scenario, runs=5, first_seed=2**64 - 2)


def test_the_pendulum_written_as_equations_swings_up():
    pendulum = recede.Scenario.builtin("pendulum")
    assert pendulum.state_names == ["x", "theta", "v", "omega"]
    assert pendulum.control_names == ["F"]
    run = recede.run(pendulum, seed=0)
    assert run.summary["reached_goal"] is True
    # It starts hanging down (theta = pi) and ends upright, within the force limit.
    assert run.truth[0, 1] == pytest.approx(math.pi)
    assert abs(math.remainder(run.truth[-1, 1], 2 * math.pi)) < 0.1
    assert np.all(np.abs(run.controls[:, 0]) <= 80 + 1e-9)


def test_equations_from_toml_text_with_an_error_name_the_column(seed_scenario):
    text = recede.Scenario.builtin("pendulum").to_toml()
    broken = text.replace("g*sin(theta)", "g*sin(thetaa)", 1)
    assert broken != text
    with pytest.raises(recede.ScenarioError, match="unknown symbol 'thetaa'"):
        recede.Scenario.from_toml(broken)
