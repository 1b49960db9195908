"""The slung-load trials: statistics over trainings, resumable runs, typed refusals."""

import json
import os

import numpy as np
import pytest

from ferl_ctrl import stats
from ferl_ctrl.exceptions import FerlValueError
from ferl_ctrl.experiments import slung_trials as st


def _flight(e3d, p05, p1, scale=1.0):
    """A results.json with per-window RMSE rows (the same value in every window, wind x2)."""
    def row(v):
        return {ax: [v * scale, v * scale, v * scale, 2 * v * scale]
                for ax in ("x", "y", "z", "3d")}
    return {"rows": {"policy L=0.5": row(p05), "policy L=1": row(p1), "ensemble": row(e3d)},
            "windows": [[20.0, 35.0], [35.0, 50.0], [50.0, 65.0], [65.0, 80.0]],
            "info": {"training": {"success": [True, False], "env_steps": [100, 200],
                                  "wall_time": 5.0}}}


FLIGHTS = [_flight(0.020, 0.040, 0.030), _flight(0.025, 0.035, 0.024),
           _flight(0.022, 0.050, 0.029)]


def test_summary_medians_ranges_and_windows_are_those_of_the_flights():
    s = st.summarize(FLIGHTS, n_boot=200)
    assert s["n_trials"] == 3 and s["format"] == st.FORMAT
    ens = s["controllers"]["ensemble"]
    assert ens["calm"]["3d"]["median"] == pytest.approx(0.022)
    assert ens["wind"]["3d"]["median"] == pytest.approx(0.044)           # the wind window
    assert (ens["calm"]["x"]["min"], ens["calm"]["x"]["max"]) == pytest.approx((0.020, 0.025))
    assert ens["calm"]["3d"]["low"] <= 0.022 <= ens["calm"]["3d"]["high"]
    assert s["conditions"]["calm"]["window"] == [50.0, 65.0]
    assert s["conditions"]["wind"]["window"] == [65.0, 80.0]
    assert s["training"] == {"agents_succeeded": 3, "agents": 6, "env_steps_per_trial": 300,
                             "wall_time_s_per_trial": 5.0}


def test_comparisons_are_ensemble_minus_single_paired_with_holm_over_all():
    s = st.summarize(FLIGHTS, n_boot=200)
    comps = s["comparisons"]
    assert len(comps) == s["holm_family"] == 2 * 4 * 2          # conditions x axes x singles
    c = next(c for c in comps if (c["condition"], c["axis"], c["against"])
             == ("calm", "3d", "policy L=0.5"))
    d = np.array([0.020 - 0.040, 0.025 - 0.035, 0.022 - 0.050])
    assert c["median_difference"] == pytest.approx(np.median(d))
    assert c["better_in"] == 3 and c["n"] == 3
    assert c["pvalue"] == pytest.approx(stats.wilcoxon_signed_rank(d)["pvalue"])   # 0.25
    c1 = next(c for c in comps if (c["condition"], c["axis"], c["against"])
              == ("calm", "3d", "policy L=1"))
    assert c1["better_in"] == 2                  # trial 1: 0.025 against 0.024
    adj = stats.holm([c["pvalue"] for c in comps])
    assert [c["pvalue_holm"] for c in comps] == pytest.approx(adj.tolist())


def test_markdown_shows_the_numbers_of_the_summary():
    s = st.summarize(FLIGHTS, n_boot=200)
    md = st.markdown(s)
    assert "over 3 training trials" in md and "Holm over all 16 comparisons" in md
    assert "| ensemble | 0.0220 [" in md
    assert "| calm | 3d | policy L=0.5 | -0.0200 [" in md
    assert "3 of 6 agents passed" in md


def test_summarize_refuses_no_flights():
    with pytest.raises(FerlValueError, match="at least one"):
        st.summarize([])


@pytest.mark.parametrize("kw, words", [
    ({"n_trials": 0}, ("n_trials", "0")),
    ({"L_train": (0.5, 0.75, 1.0)}, ("L_train", "two")),
    ({"executor": "threads"}, ("executor", "threads", "serial")),
    ({"train_steps": -5}, ("train_steps", "-5")),
])
def test_bad_settings_raise_typed_errors_that_show_the_value(kw, words):
    with pytest.raises(ValueError) as err:
        st.SlungTrialsConfig(**kw)
    for w in words:
        assert w in str(err.value)


def _fake_run(monkeypatch, calls):
    """_train writes bank markers and run_slung_load writes results.json; both count calls."""
    def train(config, out_dir, progress):
        calls["train"] += 1
        for j in range(config.n_trials):
            b = os.path.join(st._trial_dir(out_dir, j), "bank")
            os.makedirs(b, exist_ok=True)
            open(os.path.join(b, "bank.json"), "w").close()

    class Res:
        def __init__(self, flight):
            self.rows = flight["rows"]

    def fly(cfg, out_dir):
        calls["fly"] += 1
        j = int(os.path.basename(out_dir)[1:])
        with open(os.path.join(out_dir, "results.json"), "w") as f:
            json.dump(FLIGHTS[j], f)
        return Res(FLIGHTS[j])

    monkeypatch.setattr(st, "_train", train)
    monkeypatch.setattr(st, "run_slung_load", fly)


def test_a_rerun_continues_from_the_saved_banks_and_flights(tmp_path, monkeypatch):
    calls = {"train": 0, "fly": 0}
    _fake_run(monkeypatch, calls)
    cfg = st.SlungTrialsConfig(n_trials=3, train_steps=10)
    first = st.run_slung_trials(cfg, tmp_path, progress=False)
    assert calls == {"train": 1, "fly": 3}
    os.remove(os.path.join(st._trial_dir(tmp_path, 1), "results.json"))   # one flight lost
    again = st.run_slung_trials(cfg, tmp_path, progress=False)
    assert calls == {"train": 1, "fly": 4}                                # only it is redone
    assert again["controllers"] == first["controllers"]
    with open(tmp_path / "summary.md") as f:
        assert f.read() == st.markdown(again)
    assert (tmp_path / "slung_trials.png").stat().st_size > 0


def test_a_folder_of_another_run_is_refused_before_any_training(tmp_path, monkeypatch):
    calls = {"train": 0, "fly": 0}
    _fake_run(monkeypatch, calls)
    st.run_slung_trials(st.SlungTrialsConfig(n_trials=2, train_steps=10), tmp_path,
                        progress=False)
    with pytest.raises(FerlValueError, match="n_trials': 2") as err:
        st.run_slung_trials(st.SlungTrialsConfig(n_trials=3, train_steps=10), tmp_path,
                            progress=False)
    assert "new --out" in str(err.value) and calls["train"] == 1


@pytest.mark.slow
def test_tiny_run_trains_all_trials_in_lockstep_and_trial_zero_is_the_single_pair(tmp_path):
    from ferl_ctrl.rl import agent_seed

    cfg = st.SlungTrialsConfig(n_trials=2, train_steps=600)
    s = st.run_slung_trials(cfg, tmp_path, progress=False)
    assert s["n_trials"] == 2 and len(s["comparisons"]) == 16
    seeds = []
    for j in range(2):
        with open(os.path.join(st._trial_dir(tmp_path, j), "training_report.json")) as f:
            seeds.append(json.load(f)["seeds"])
    assert seeds == [[[agent_seed(0, 0, 0)], [agent_seed(0, 1, 0)]],
                     [[agent_seed(0, 2, 0)], [agent_seed(0, 3, 0)]]]
    with open(os.path.join(st._trial_dir(tmp_path, 0), "results.json")) as f:
        flight = json.load(f)
    assert flight["policies"] == "ddpg" and set(flight["rows"]) == set(st.CONTROLLERS)
