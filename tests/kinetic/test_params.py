import math

import pytest

from kinetic import ParameterError, Parameters, VelocityGrid


@pytest.mark.parametrize("kw, name", [
    ({"r": 1.5}, "r"), ({"r": 0.0}, "r"), ({"tau": -1.0}, "tau"), ({"tau": 0.0}, "tau"),
    ({"T_F": 0.0}, "T_F"), ({"density": -2.0}, "density"), ({"Lambda": 0.0}, "lambda"),
    ({"kernel": "bgk"}, "kernel"), ({"r": float("nan")}, "r"), ({"tau": "x"}, "tau"),
])
def test_invalid_parameters_name_value_and_range(kw, name):
    with pytest.raises(ParameterError) as exc:
        Parameters(**kw)
    msg = str(exc.value)
    assert msg.startswith(name)
    assert "valid" in msg


def test_free_cooling_and_roundtrip():
    p = Parameters(tau=math.inf)
    assert p.free_cooling
    assert Parameters.from_dict(p.to_dict()) == p


def test_maxwell_expected_temperature_solves_energy_balance():
    p = Parameters(kernel="maxwell", r=0.5, tau=10.0)
    T = p.expected_temperature()
    assert abs((p.T_F - T) / p.tau - p.gaussian_dissipation(T)) < 1e-15


def test_hard_rod_expected_temperature_solves_gaussian_balance():
    p = Parameters()
    T = p.expected_temperature()
    assert 0 < T < p.T_F
    assert abs((p.T_F - T) / p.tau - p.gaussian_dissipation(T)) < 1e-14


@pytest.mark.parametrize("nv, vmax", [(3, 1.0), (15, 1.0), (64, 0.0), (64, -1.0), (2.5, 1.0)])
def test_invalid_grid(nv, vmax):
    with pytest.raises(ParameterError):
        VelocityGrid(nv, vmax)


def test_default_grid_follows_granular_temperature():
    cold = VelocityGrid.for_parameters(Parameters(tau=1e4))
    hot = VelocityGrid.for_parameters(Parameters(tau=1e-3))
    assert cold.vmax < 0.2 * hot.vmax
    g = VelocityGrid(64, 2.0)
    P = g.gaussian(2.0, 0.3)
    assert abs(P.sum() * g.dv - 2.0) < 1e-14
