"""python-control conventions of rollout and of the rates (issue 30, items 1 and 5)."""

import json
import pickle

import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl.metrics import Rate
from ferl_ctrl.models import pendulum


def _law(x, psi):
    return (-x @ [300.0, 150.0])[:, None]


@pytest.fixture(scope="module")
def plant():
    return pendulum.plant(u_max=50.0)


def test_rollout_T_equals_steps_bit_for_bit(plant):
    psi = [[7.0, 1.0], [6.0, 2.5]]
    by_steps = fc.rollout(plant, fc.EnergySwingUp(u_max=50.0), psi, [np.pi, 0.0], steps=120)
    by_T = fc.rollout(plant, fc.EnergySwingUp(u_max=50.0), psi, [np.pi, 0.0],
                      T=np.arange(121) * plant.dt)
    for name in ("time", "states", "actions", "params", "terminated"):
        assert np.array_equal(getattr(by_T, name), getattr(by_steps, name)), name
    assert by_T.states.tobytes() == by_steps.states.tobytes()
    # the usual spelling of a time vector (linspace, rounding in the last bits) is accepted
    T = np.linspace(0.0, 120 * plant.dt, 121)
    again = fc.rollout(plant, fc.EnergySwingUp(u_max=50.0), psi, [np.pi, 0.0], T=T)
    assert again.states.tobytes() == by_steps.states.tobytes()


def test_rollout_T_with_schedule_and_noise_equals_steps(plant):
    kw = dict(schedule={"m": [(1.0, 2.0)]}, noise_std=[1e-3, 1e-3], seed=3)
    a = fc.rollout(plant, _law, {"l": 7.0, "m": 1.0}, [0.2, 0.0], steps=60, **kw)
    b = fc.rollout(plant, _law, {"l": 7.0, "m": 1.0}, [0.2, 0.0], T=np.arange(61) * 0.05, **kw)
    assert np.array_equal(a.states, b.states) and np.array_equal(a.params, b.params)
    assert np.array_equal(a.measurements, b.measurements)


@pytest.mark.parametrize("T, err, needles", [
    (np.arange(11) * 0.1, fc.FerlValueError, ("spaced", "0.05", "0.1")),
    (np.arange(1, 12) * 0.05, fc.FerlValueError, ("start at 0", "0.05")),
    (np.array([0.0, 0.05, 0.12, 0.15]), fc.FerlValueError, ("T[2] = 0.12",)),
    (np.zeros((2, 3)), fc.FerlDimension, ("1-D", "(2, 3)")),
    (np.array([0.0]), fc.FerlDimension, ("at least 2",)),
    (np.array([0.0, np.nan]), fc.FerlValueError, ("T",)),
    ("0:10", fc.FerlArgument, ("time vector", "'0:10'")),
])
def test_rollout_refuses_a_bad_T(plant, T, err, needles):
    with pytest.raises(err) as info:
        fc.rollout(plant, _law, {"l": 7.0, "m": 1.0}, [0.2, 0.0], T=T)
    for needle in needles:
        assert needle in str(info.value), str(info.value)


def test_rollout_needs_steps_or_T_not_both(plant):
    with pytest.raises(fc.FerlArgument, match="steps=N .* or T="):
        fc.rollout(plant, _law, {"l": 7.0, "m": 1.0}, [0.2, 0.0])
    with pytest.raises(fc.FerlArgument, match="not both"):
        fc.rollout(plant, _law, {"l": 7.0, "m": 1.0}, [0.2, 0.0], steps=10,
                   T=np.arange(11) * 0.05)


def test_T_with_another_dt_for_a_continuous_plant(plant):
    res = fc.rollout(plant, _law, {"l": 7.0, "m": 1.0}, [0.2, 0.0], dt=0.02,
                     T=np.arange(51) * 0.02)
    assert res.states.shape == (1, 51, 2) and np.isclose(res.time[-1], 1.0)


def test_to_response_is_python_controls_order(plant):
    res = fc.rollout(plant, _law, [[7.0, 1.0], [6.0, 2.0]], [0.2, 0.0], steps=40)
    resp = res.to_response(1)
    assert resp.outputs.shape == resp.states.shape == (2, 41)
    assert np.array_equal(resp.time, res.time)
    assert np.array_equal(resp.outputs, res.states[1].T)
    assert np.array_equal(resp.inputs[:, :-1], res.actions[1].T)


def test_quickstart_points_to_the_python_control_view():
    import pathlib

    text = (pathlib.Path(__file__).resolve().parents[1] / "docs/guide/quickstart.rst").read_text()
    first = text.index("fc.rollout(")
    assert "to_response" in text and "T=" in text
    assert text.index("to_response") < text.index("fc.pretrained.load"), \
        "to_response is shown where rollout first appears"
    assert first < text.index("to_response")


def test_failure_rate_prints_rounded_and_is_a_float():
    ok = np.ones(1600, dtype=bool)
    ok[:16] = False
    rate = fc.failure_rate(ok)
    assert repr(rate) == str(rate) == "1.00 % (16 of 1600)" == f"{rate}"
    assert isinstance(rate, float) and isinstance(rate, Rate)
    assert rate == 1.0 - ok.mean() and rate < 0.02 and 0.0 < rate
    assert (rate.count, rate.total) == (16, 1600)
    assert type(100 * rate) is float and f"{100 * rate:.2f}" == "1.00"
    assert round(rate, 4) == 0.01 and type(round(rate, 4)) is float
    assert json.loads(json.dumps({"ferl": rate}))["ferl"] == float(rate)
    assert json.dumps([rate]) == f"[{float(rate)!r}]"
    assert np.asarray([rate, rate]).dtype == np.float64
    assert (np.array([0.005, 0.02]) < rate).tolist() == [True, False]
    assert np.float64(rate) == rate and np.isclose(rate, 0.01)
    back = pickle.loads(pickle.dumps(rate))
    assert back == rate and repr(back) == repr(rate)
    assert repr(fc.failure_rate([True, True])) == "0.00 % (0 of 2)"
