from pathlib import Path

import numpy as np
import pytest
import yaml

from omniwmr_opt.model import default_robot_model
from omniwmr_opt.planners import compiled


@pytest.fixture(scope="session", autouse=True)
def vm_derivatives():
    """The suite runs on CasADi's VM (OMNIWMR_OPT_COMPILE=off, inherited by the CLI subprocesses): no
    background compiles of every structure a test builds; tests/test_compiled_derivatives.py turns the
    compiled path on where it tests it."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("OMNIWMR_OPT_COMPILE", "off")
        yield


@pytest.fixture
def no_compile_queue_left():
    """A test that fails between a build and ``compiled.start_queued`` leaves no queued compile for pytest's
    exit (tests that compile: ``pytestmark = pytest.mark.usefixtures("no_compile_queue_left")``)."""
    yield
    compiled._queue.clear()
    compiled.atexit.unregister(compiled.start_queued)


needs_compiler = pytest.mark.skipif(compiled.c_compiler() is None, reason="no C compiler on this machine")


@pytest.fixture(scope="session")
def model():
    return default_robot_model()


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


def random_states(rng, model, n):
    """n random states: platform anywhere, arm joints inside their limits, random rates/accelerations."""
    lim = model.arm.position_limits
    q = np.empty((n, 8))
    q[:, 0:2] = rng.uniform(-3, 3, (n, 2))
    q[:, 2] = rng.uniform(-np.pi, np.pi, n)
    q[:, 3:] = rng.uniform(lim[:, 0], lim[:, 1], (n, 5))
    qd = rng.normal(0, 1, (n, 8))
    qdd = rng.normal(0, 2, (n, 8))
    return q, qd, qdd


PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def problem_data(name: str, changes: dict) -> dict:
    """The mapping of ``problems/<name>.yaml`` with ``changes`` applied ({"a.b.c": value}, creating
    sections as needed)."""
    data = yaml.safe_load((PROBLEMS / f"{name}.yaml").read_text())
    for path, value in changes.items():
        d = data
        keys = path.split(".")
        for k in keys[:-1]:
            d = d.setdefault(k, {})
        d[keys[-1]] = value
    return data
