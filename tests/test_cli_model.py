"""``ferl train/evaluate --model package.module:function``: banks of any plant.

A tiny user model (a first-order lag with an uncertain time constant) lives in
a temporary module; the CLI imports it because the command line names it, the
manifest records the spec, and :func:`ferl_ctrl.pretrained.load` imports it
again only with ``trusted=True``.
"""

import json
import os
import subprocess
import sys
import textwrap

import pytest

import ferl_ctrl as fc
from ferl_ctrl import cli, pretrained

MODULE = textwrap.dedent('''
    """A user's plant family: a first-order lag, tau in [0.5, 1.5] s."""
    import os

    import casadi as ca

    import ferl_ctrl as fc
    from ferl_ctrl.rl import Task

    MARKER = os.environ.get("FERL_TEST_MARKER")
    if MARKER:                               # shows whether importing ran this module
        with open(MARKER, "w") as fh:
            fh.write("imported")


    def lag_task():
        x, u, p = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("p")
        sat = ca.fmin(ca.fmax(u, -1), 1)
        plant = fc.Plant("lag", x, u, p, (sat - x) / p, ["y"], ["u"], ["tau"], {"tau": 1.0},
                         fc.ParameterSpace(tau=(0.5, 1.5)), dt=0.1, input_bounds=(-1, 1))
        return Task.from_names(plant, "y", x0={"y": 1.0}, steps=40, tol=0.2)


    def not_a_task():
        return 42

    LIMIT = 3.0
''')


@pytest.fixture()
def usermod(tmp_path, monkeypatch):
    """The user's module ``ferl_usermod`` on sys.path (and on PYTHONPATH for children)."""
    folder = tmp_path / "src"
    folder.mkdir()
    (folder / "ferl_usermod.py").write_text(MODULE)
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.delitem(sys.modules, "ferl_usermod", raising=False)
    return folder


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """One tiny ``ferl train --model`` run (2 centres, 1000 env steps each), shared."""
    root = tmp_path_factory.mktemp("model-bank")
    folder = root / "src"
    folder.mkdir()
    (folder / "ferl_usermod.py").write_text(MODULE)
    sys.path.insert(0, str(folder))
    sys.modules.pop("ferl_usermod", None)
    out = root / "lag-c2"
    try:
        status = cli.main(["train", "--model", "ferl_usermod:lag_task", "--clusters", "2",
                           "--steps", "1000", "--validation", "0", "--retries", "0",
                           "--patience", "0", "--keep-partial", "--out", str(out)])
    finally:
        sys.path.remove(str(folder))
        sys.modules.pop("ferl_usermod", None)
    assert status == 0
    return folder, out


def test_train_writes_a_bank_whose_manifest_names_the_model(trained):
    _, out = trained
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["model"] == "ferl_usermod:lag_task"
    assert manifest["name"] == "lag-c2" and manifest["param_names"] == ["tau"]
    assert manifest["space"] == {"tau": [0.5, 1.5]}
    assert "u_max" not in manifest["pretrain"] and manifest["pretrain"]["model"] == \
        "ferl_usermod:lag_task"
    assert sorted(os.listdir(out)) == ["bank", "manifest.json", "partition.json"]


def test_evaluate_with_model_runs(trained, tmp_path, monkeypatch, capsys):
    folder, out = trained
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.delitem(sys.modules, "ferl_usermod", raising=False)
    target = tmp_path / "eval.json"
    assert cli.main(["evaluate", "--model", "ferl_usermod:lag_task", str(out), "--plants",
                     "20", "--json", str(target)]) == 0
    res = json.loads(target.read_text())
    assert res["model"] == "ferl_usermod:lag_task" and res["n_plants"] == 20
    assert {"ferl", "ferl_hull", "nearest", "lqr", "single-0", "single-1"} <= \
        set(res["methods"])
    lo, hi = res["methods"]["lqr"]["wilson95"]
    assert lo <= res["methods"]["lqr"]["failure"] <= hi
    assert res["methods"]["lqr"]["failures"] == 0         # the lag is easy for LQR
    assert "held-out plants" in capsys.readouterr().out


def test_evaluate_without_model_says_how(trained, capsys):
    _, out = trained
    assert cli.main(["evaluate", str(out)]) == 2
    err = capsys.readouterr().err
    assert "trusted=True" in err and "--model ferl_usermod:lag_task" in err


def _load_in_child(out, folder, trusted, marker):
    code = textwrap.dedent(f"""
        import ferl_ctrl as fc
        try:
            pre = fc.pretrained.load("lag-c2", path={str(out)!r}, trusted={trusted})
            print("OK", pre.task.name, pre.task.plant.param_names)
        except fc.FerlValueError as err:
            print("REFUSED", err)
    """)
    env = {**os.environ, "PYTHONPATH": str(folder), "FERL_TEST_MARKER": str(marker),
           "OMP_NUM_THREADS": "1"}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_load_in_a_fresh_process_imports_only_when_trusted(trained, tmp_path):
    folder, out = trained
    marker = tmp_path / "imported.txt"
    text = _load_in_child(out, folder, False, marker)
    assert text.startswith("REFUSED") and "trusted=True" in text and "task=" in text
    assert not marker.exists()                            # the module never ran
    text = _load_in_child(out, folder, True, marker)
    assert text.startswith("OK lag-task ('tau',)")
    assert marker.exists()


def test_load_with_the_task_given_imports_nothing(trained, usermod):
    _, out = trained
    import ferl_usermod

    pre = pretrained.load("lag-c2", path=out, task=ferl_usermod.lag_task())
    assert pre.task.name == "lag-task" and len(pre.bank) == 2
    with pytest.raises(fc.FerlArgument, match="must be a ferl_ctrl Task"):
        pretrained.load("lag-c2", path=out, task="ferl_usermod:lag_task")


@pytest.mark.parametrize("spec", ["ferl_usermod", "ferl_usermod.lag_task", "a/b.py:f",
                                  "ferl_usermod:", ":lag_task", "ferl usermod:lag_task",
                                  "ferl_usermod:lag_task()", "1mod:f"])
def test_malformed_specs_are_refused_with_the_form(spec, usermod, tmp_path, capsys):
    with pytest.raises(fc.FerlValueError, match="package.module:function"):
        pretrained.model_task(spec)
    assert cli.main(["train", "--model", spec, "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert repr(spec) in err and "package.module:function" in err


def test_specs_that_do_not_give_a_task_are_refused(usermod, tmp_path, capsys):
    with pytest.raises(fc.FerlArgument, match="returned a int, not a ferl_ctrl Task"):
        pretrained.model_task("ferl_usermod:not_a_task")
    with pytest.raises(fc.FerlArgument, match="names a float, not a function"):
        pretrained.model_task("ferl_usermod:LIMIT")
    with pytest.raises(fc.FerlValueError, match="has no 'missing'"):
        pretrained.model_task("ferl_usermod:missing")
    with pytest.raises(fc.FerlValueError, match="cannot be imported"):
        pretrained.model_task("no_such_module_xyz:f")
    assert cli.main(["evaluate", "--model", "ferl_usermod:not_a_task", "pendulum-c10"]) == 2
    assert "not a ferl_ctrl Task" in capsys.readouterr().err


def test_pendulum_options_are_refused_with_model(usermod, tmp_path, capsys):
    with pytest.raises(SystemExit):
        cli.main(["train", "--model", "ferl_usermod:lag_task", "--u-max", "30", "--out",
                  str(tmp_path / "b")])
    assert "--u-max" in capsys.readouterr().err
    with pytest.raises(fc.FerlValueError, match="belong to the pendulum"):
        from ferl_ctrl.experiments.pretrain import PretrainConfig

        PretrainConfig(model="ferl_usermod:lag_task", box={"l": (1, 2), "m": (1, 2)})


def test_a_task_for_other_parameters_is_refused(trained, usermod):
    _, out = trained
    from ferl_ctrl.models import cartpole

    with pytest.raises(fc.FerlValueError, match="parameters"):
        pretrained.load("lag-c2", path=out, task=cartpole.task())
