"""recede: receding-horizon control and estimation (nonlinear MPC + MHE) for mobile robots.

A thin layer over the Rust crates: scenarios are loaded and checked, runs simulated and run
folders written by the same code as the ``recede`` command line, so files, limits and error
messages are the same.

>>> import recede
>>> run = recede.run(recede.Scenario.builtin("seed"), seed=0)
>>> run.summary["reached_goal"]
True
"""

from ._recede import (
    Mhe,
    Mpc,
    Run,
    RunError,
    Scenario,
    ScenarioError,
    __version__,
    montecarlo,
    run,
)

__all__ = [
    "Mhe",
    "Mpc",
    "Run",
    "RunError",
    "Scenario",
    "ScenarioError",
    "__version__",
    "montecarlo",
    "run",
]
