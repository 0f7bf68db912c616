import numpy as np
import pytest

from pusupu_dynamics.geometry import Geometry
from pusupu_dynamics.kinematics import inverse_kinematics
from pusupu_common.validation import InputError


@pytest.fixture(scope="session")
def geom():
    return Geometry.default()


def random_states(geom, n, seed=0):
    """Reachable random states spread over the workspace, with large rates so that the
    velocity and acceleration terms are not drowned by gravity."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        q = np.array([*rng.uniform(-0.08, 0.08, 2), geom.home_height_m + rng.uniform(-0.06, 0.06),
                      *rng.uniform(-0.12, 0.12, 3)])
        try:
            inverse_kinematics(geom, q)
        except InputError:
            continue
        qd = np.concatenate([rng.uniform(-0.5, 0.5, 3), rng.uniform(-1.0, 1.0, 3)])
        qdd = np.concatenate([rng.uniform(-5.0, 5.0, 3), rng.uniform(-10.0, 10.0, 3)])
        out.append((q, qd, qdd))
    q, qd, qdd = (np.array(x) for x in zip(*out))
    return q, qd, qdd


@pytest.fixture(scope="session")
def states():
    """The random_states function (test modules cannot import conftest under importlib mode)."""
    return random_states
