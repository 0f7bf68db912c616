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


class Production:
    """The production path's quantities over a batch (..., 6), from the compiled kernels in
    ``fast`` (what the planner and the plant call), for the validation tests to check."""

    def __init__(self, geom):
        from pusupu_dynamics import fast
        self.geom, self.fast = geom, fast

    def _per_sample(self, field, q, qd=None):
        q = np.asarray(q, dtype=float)
        qd = np.zeros_like(q) if qd is None else np.asarray(qd, dtype=float)
        flat = [getattr(self.fast.plant_terms(self.geom, a, b), field)
                for a, b in zip(q.reshape(-1, 6), qd.reshape(-1, 6))]
        return np.stack(flat).reshape(q.shape[:-1] + flat[0].shape)

    def inverse_kinematics(self, q):
        z = np.zeros_like(np.asarray(q, dtype=float))
        return self.fast.solve(self.geom, q, z, z, methods=()).slider_m

    def slider_jacobian(self, q):
        return self._per_sample("J_A", q)

    def mass_matrix(self, q):
        return self._per_sample("M", q)

    def bias_force(self, q, qd):
        return self._per_sample("h", q, qd)

    def force_matrix(self, q):
        return self._per_sample("G", q)

    def generalized_force(self, q, qd, qdd, external_wrench=None):
        return self.fast.solve(self.geom, q, qd, qdd, methods=(), external_wrench=external_wrench).F_prime


@pytest.fixture(scope="session")
def production(geom):
    return Production(geom)
