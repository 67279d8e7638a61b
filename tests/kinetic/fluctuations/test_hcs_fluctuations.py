"""The linear noise approximation in the cooling state (kinetic.fluctuations.hcs): its start,
its flow maps against an independent integration, its stationary limit above k_c and its
growth below."""

import json
import math

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from kinetic import Parameters
from kinetic.cli import main
from kinetic.fluctuations.hcs import CoolingFluctuations
from kinetic.homogeneous.cooling import scaled_grid
from kinetic.linear.hcs import largest_growth_rate
from kinetic.params import ParameterError

from ...contract import call_cli, inside_empty_directory


@pytest.fixture(scope="module")
def lna():
    p = Parameters(r=0.7, tau=math.inf)
    return CoolingFluctuations(p, scaled_grid(p, dc=0.2), window=0.5)


def test_starts_from_the_ideal_gas(lna):
    C0 = lna.covariances(0.3, [0.0])[0]
    assert np.allclose(C0, np.diag(lna.counts))
    assert lna.structure_factor(0.3, [0.0])[0] == pytest.approx(1.0, abs=1e-13)


def test_flow_maps_against_runge_kutta(lna):
    """dC/ds = L C + C L^H + B integrated by DOP853 at tight tolerance, against the ladder of
    exact flow maps (one time: the ladder's doubling and its remainder step both enter)."""
    k = 0.2
    L, B = lna.operator(k), lna.noise(k)
    n = L.shape[0]

    def rhs(_s, y):
        C = y.reshape(n, n)
        return (L @ C + C @ L.conj().T + B).reshape(-1)

    sol = scipy.integrate.solve_ivp(rhs, (0.0, 1.3), np.diag(lna.counts).astype(complex)
                                    .reshape(-1), method="DOP853", rtol=1e-10, atol=1e-13,
                                    t_eval=[1.3])
    ours = lna.structure_factor(k, [1.0, 1.3])[1:]
    theirs = [sol.y[:, 0].reshape(n, n).sum().real]
    assert ours == pytest.approx(theirs, rel=1e-7)


def test_stable_k_relaxes_to_the_lyapunov_solution(lna):
    """Above k_c every mode decays: S(k, s) tends to 1^T C 1 with L C + C L^H + B = 0."""
    k = 1.5
    assert largest_growth_rate(lna.op, k) < 0
    C = scipy.linalg.solve_continuous_lyapunov(lna.operator(k), -lna.noise(k))
    S_inf = float(C.sum().real)
    assert lna.structure_factor(k, [80.0])[0] == pytest.approx(S_inf, rel=1e-6)
    assert S_inf > 1.0                       # the cooling gas is more compressible than ideal


def test_unstable_k_grows_at_twice_its_eigenvalue(lna):
    """Below k_c the top eigenvalue of L_k (with the window's cross part: 0.2535 against
    0.2543 for local collisions at k = 0.1) sets the growth of S: 2 lambda."""
    k = 0.1
    lam = float(np.linalg.eigvals(lna.operator(k)).real.max())
    assert lam != pytest.approx(largest_growth_rate(lna.op, k), rel=1e-3)
    S = lna.structure_factor(k, [40.0, 44.0])
    assert lam > 0
    assert math.log(S[1] / S[0]) / 4.0 == pytest.approx(2 * lam, rel=1e-3)


@pytest.mark.parametrize("k, times", [(0.0, [1.0]), (0.1, []), (0.1, [-1.0]),
                                      (0.1, [1e5]), (math.inf, [1.0])])
def test_bad_inputs(lna, k, times):
    with pytest.raises(ParameterError):
        lna.structure_factor(k, times)


def test_cli_structure_factor_in_the_cooling_state():
    with inside_empty_directory():
        code, out, err = call_cli(main, ["modes", "--tau", "inf", "--r", "0.7", "--vmax", "12",
                                         "--nv", "120", "--k", "0.1,1.0", "--times", "0,2,5",
                                         "--structure-factor", "--window", "0.5", "--json",
                                         "--no-plot"])
        assert code == 0, err
        doc = json.loads(out.strip().splitlines()[-1])
        S = np.array(doc["structure_factor"])
        assert S.shape == (2, 3) and np.allclose(S[:, 0], 1.0)
        assert S[0, 2] > S[0, 1] > 1.0         # below k_c: growing
        code, out, err = call_cli(main, ["modes", "--tau", "inf", "--k", "0.1",
                                         "--structure-factor", "--no-plot"])
        assert code == 2 and "--times" in err
