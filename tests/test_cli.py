"""The ``ferl`` command line: one-line errors, exit codes, up-front path checks, help."""

import argparse
import json
import os
import subprocess
import sys

import pytest

import ferl_ctrl as fc
from ferl_ctrl import cli, pretrained
from ferl_ctrl.cli import main

FERL = os.path.join(os.path.dirname(sys.executable), "ferl")


def _one_line_error(capsys, *needles):
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("ferl: error: "), err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in lines[0], (needle, err)
    return lines[0]


@pytest.fixture
def no_evaluation(monkeypatch):
    """Fail the test if the (long) evaluation is started."""
    from ferl_ctrl.experiments import failures

    def boom(*args, **kwargs):
        raise AssertionError("the evaluation ran although an argument was bad")

    monkeypatch.setattr(failures, "run_failure_stats", boom)


def _small_bank(folder):
    space = fc.ParameterSpace(l=(6.0, 8.0), m=(0.5, 2.5))
    part = fc.fcm(space.grid(4), 4, space=space, seed=0)
    bank = fc.PolicyBank([fc.LinearPolicy([[400.0, 150.0]], u_max=50.0,
                                          observation="pendulum_wrap") for _ in range(4)])
    pretrained.save(folder, bank, part, {"algo": "lqr-like"})
    return folder


# --- version and help -------------------------------------------------------------

def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"ferl {fc.__version__}"


def _all_parsers(parser):
    yield parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                yield from _all_parsers(sub)


def test_every_option_has_help():
    for parser in _all_parsers(cli._parser()):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                assert all(c.help for c in action._choices_actions), parser.prog
                continue
            assert action.help and action.help != argparse.SUPPRESS, \
                (parser.prog, action.option_strings or action.dest)


@pytest.mark.parametrize("argv", [["--help"], ["demo", "--help"], ["evaluate", "--help"],
                                  ["reproduce", "--help"], ["status", "--help"]])
def test_help_is_plain_text(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "usage: ferl" in out
    for markup in ("``", ":mod:", ":class:", ":func:", "\\"):
        assert markup not in out, (markup, out)


def test_plain_converts_rst():
    text = cli.plain_text("The ``ferl`` tool, see :mod:`ferl_ctrl.pretrained` and "
                      ":class:`~ferl_ctrl.FuzzyEnsemble`, `x`, \\theta")
    assert text == "The ferl tool, see ferl_ctrl.pretrained and ferl_ctrl.FuzzyEnsemble, " \
                   "x, theta"


# --- typed errors: one line, exit 2 -----------------------------------------------

def test_unknown_bank(capsys):
    assert main(["evaluate", "no-such-bank"]) == 2
    _one_line_error(capsys, "'no-such-bank'", "pendulum-c10")


def test_folder_without_manifest(tmp_path, capsys):
    assert main(["evaluate", str(tmp_path)]) == 2
    _one_line_error(capsys, "manifest.json", str(tmp_path))


def test_corrupt_bank_folder(tmp_path, capsys, no_evaluation):
    folder = _small_bank(tmp_path / "bank")
    (folder / "manifest.json").write_text("{not json")
    assert main(["evaluate", str(folder)]) == 2
    _one_line_error(capsys, "manifest.json")


def test_bank_without_partition(capsys):
    if "pendulum-dr" not in pretrained.available():
        pytest.skip("pendulum-dr not shipped")
    assert main(["evaluate", "pendulum-dr"]) == 2
    _one_line_error(capsys, "partition.json", "'pendulum-dr'")


@pytest.mark.parametrize("grid", ["0", "-3", "x", "2.5"])
def test_bad_grid(grid, capsys, no_evaluation):
    with pytest.raises(SystemExit) as exc:
        main(["evaluate", "pendulum-c10", "--grid", grid])
    assert exc.value.code == 2
    _one_line_error(capsys, "--grid", repr(grid), ">= 1")


def test_json_in_missing_folder_checked_before_the_work(tmp_path, capsys, no_evaluation):
    target = str(tmp_path / "nonexistent" / "d" / "out.json")
    assert main(["evaluate", "pendulum-c10", "--json", target]) == 2
    _one_line_error(capsys, "--json", target, "does not exist")


def test_json_is_a_folder(tmp_path, capsys, no_evaluation):
    assert main(["evaluate", "pendulum-c10", "--json", str(tmp_path)]) == 2
    _one_line_error(capsys, "--json", "is a folder")


@pytest.mark.parametrize("command", [["evaluate", "pendulum-c10"], ["demo"],
                                     ["reproduce", "time-varying"], ["train"]])
def test_out_is_a_file(command, tmp_path, capsys, no_evaluation, monkeypatch):
    from ferl_ctrl.experiments import demo, train_cli

    monkeypatch.setattr(demo, "run_demo", lambda *a, **k: pytest.fail("demo ran"))
    monkeypatch.setattr(train_cli, "main", lambda *a, **k: pytest.fail("training ran"))
    afile = tmp_path / "afile"
    afile.write_text("x")
    for out in (afile, afile / "sub"):
        assert main(command + ["--out", str(out)]) == 2
        _one_line_error(capsys, "--out", repr(str(out)))


def test_out_checked_before_the_work_and_created(tmp_path, capsys):
    bank = _small_bank(tmp_path / "bank")
    out = tmp_path / "new" / "deeper"
    target = tmp_path / "s.json"
    assert main(["evaluate", str(bank), "--grid", "2", "--out", str(out),
                 "--json", str(target)]) == 0
    assert (out / "failures.json").is_file()
    assert json.loads(target.read_text())["config"]["grid"] == 2
    assert "| ferl " in capsys.readouterr().out


def test_trials_dir_missing(tmp_path, capsys, no_evaluation):
    missing = str(tmp_path / "nope")
    assert main(["reproduce", "failures-c10", "--trials-dir", missing,
                 "--out", str(tmp_path / "o")]) == 2
    _one_line_error(capsys, "--trials-dir", repr(missing))


def test_ferl_error_from_train_is_one_line(monkeypatch, tmp_path, capsys):
    from ferl_ctrl.experiments import train_cli

    def bad(argv):
        raise fc.FerlValueError("total_steps=1 is less than one episode\n of 400 steps")

    monkeypatch.setattr(train_cli, "main", bad)
    assert main(["train", "--steps", "1", "--out", str(tmp_path / "t")]) == 2
    _one_line_error(capsys, "total_steps=1", "of 400 steps")
    assert not (tmp_path / "t").exists()


def test_train_out_is_checked_before_training(monkeypatch, tmp_path, capsys):
    from ferl_ctrl.experiments import train_cli

    monkeypatch.setattr(train_cli, "main", lambda *a, **k: pytest.fail("training ran"))
    afile = tmp_path / "f"
    afile.write_text("")
    assert main(["train", "--out=" + str(afile)]) == 2
    _one_line_error(capsys, "--out")
    assert main(["train", "--out", str(tmp_path / "ok"), "--checkpoint-dir",
                 str(afile / "x")]) == 2
    _one_line_error(capsys, "--checkpoint-dir")


@pytest.mark.parametrize("argv", [[], ["bogus"], ["reproduce", "nonsense"],
                                  ["evaluate"], ["demo", "--unknown"]])
def test_usage_errors_are_one_line(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    _one_line_error(capsys, "--help")


# --- other exceptions ---------------------------------------------------------------

def test_keyboard_interrupt_exits_130(monkeypatch, tmp_path, capsys):
    from ferl_ctrl.experiments import demo

    def interrupted(out):
        raise KeyboardInterrupt

    monkeypatch.setattr(demo, "run_demo", interrupted)
    assert main(["demo", "--out", str(tmp_path / "d")]) == 130
    err = capsys.readouterr().err
    assert err.strip() == "ferl: interrupted"


def test_os_error_on_a_user_path_is_one_line(monkeypatch, tmp_path, capsys):
    from ferl_ctrl.experiments import demo

    def denied(out):
        raise PermissionError(13, "Permission denied", os.path.join(out, "demo.png"))

    monkeypatch.setattr(demo, "run_demo", denied)
    assert main(["demo", "--out", str(tmp_path / "d")]) == 2
    _one_line_error(capsys, "Permission denied", "demo.png")


def test_os_error_elsewhere_keeps_its_traceback(monkeypatch, tmp_path):
    from ferl_ctrl.experiments import demo

    def missing(out):
        raise FileNotFoundError(2, "No such file or directory", "/somewhere/internal.bin")

    monkeypatch.setattr(demo, "run_demo", missing)
    with pytest.raises(FileNotFoundError):
        main(["demo", "--out", str(tmp_path / "d")])


def test_bugs_keep_their_traceback(monkeypatch, tmp_path):
    from ferl_ctrl.experiments import demo

    def bug(out):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(demo, "run_demo", bug)
    with pytest.raises(ZeroDivisionError):
        main(["demo", "--out", str(tmp_path / "d")])


# --- the installed script -----------------------------------------------------------

def _ferl(*args, cwd=None):
    if not os.path.exists(FERL):
        pytest.skip("the ferl script is not installed next to the interpreter")
    env = dict(os.environ, OMP_NUM_THREADS="1")
    return subprocess.run([FERL, *args], capture_output=True, text=True, timeout=120,
                          cwd=cwd, env=env)


def test_script_version():
    proc = _ferl("--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"ferl {fc.__version__}"


def test_script_error_is_one_line(tmp_path):
    proc = _ferl("evaluate", "pendulum-c10", "--json", str(tmp_path / "no" / "o.json"))
    assert proc.returncode == 2
    assert proc.stderr.strip().startswith("ferl: error: --json"), proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr
    assert proc.stdout == ""


def test_train_from_refines_a_saved_bank_without_training(tmp_path, capsys):
    """``ferl train --from``: budget 0 only measures the shipped bank, and saves it refined-from."""
    out = tmp_path / "refined"
    rc = main(["train", "--from", "pendulum-c10", "--target-failure", "0.1%",
               "--refine-budget", "0", "--refine-validation", "200", "--refine-check", "300",
               "--out", str(out)])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "after 0 env steps (budget spent)" in printed and ", check " in printed
    pre = pretrained.load("pendulum-c10", path=out)
    ship = pretrained.load("pendulum-c10")
    assert pre.manifest["refined_from"] == "pendulum-c10" and len(pre.bank) == 10
    (row,) = pre.manifest["refinement"]
    assert row["env_steps"] == 0 and 0 <= row["failure"] <= 1 and 0 <= row["check_failure"] <= 1
    assert (pre.manifest["refine_config"]["n_validation"],
            pre.manifest["refine_config"]["n_check"]) == (200, 300)
    assert pre.manifest["env_steps_total"] == ship.manifest["env_steps_total"]


@pytest.mark.parametrize("extra, message", [
    ([], "give --target-failure"),
    (["--target-failure", "1%", "--dr"], "and not --dr"),
])
def test_train_from_needs_a_target(extra, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["train", "--from", "pendulum-c10", "--out", str(tmp_path / "o")] + extra)
    assert exc.value.code == 2 and message in capsys.readouterr().err


def test_train_from_refuses_another_torque(tmp_path, capsys):
    rc = main(["train", "--from", "pendulum-c10", "--target-failure", "1%", "--u-max", "30",
               "--refine-budget", "0", "--out", str(tmp_path / "o")])
    assert rc != 0 and "u_max=50.0" in capsys.readouterr().err


@pytest.mark.parametrize("name, seeds, dr", [("trials-c10", "0-9", "0-9"),
                                             ("trials-c30", "0-2", None)])
def test_reproduce_trials_runs_the_committed_design(name, seeds, dr, tmp_path, monkeypatch):
    """``ferl reproduce trials-cK`` asks for the trials of docs/results/trials-cK-v64."""
    import os

    from ferl_ctrl.experiments import trials
    from ferl_ctrl.experiments.pretrain import PretrainConfig

    seen = []
    monkeypatch.setattr(trials, "main", lambda argv: seen.append(argv) or 0)
    out = str(tmp_path / "t")
    assert main(["reproduce", name, "--out", out]) == 0
    (argv,) = seen

    def opt(flag):
        return argv[argv.index(flag) + 1] if flag in argv else None
    assert opt("--clusters") == name.split("-c")[1] and opt("--seeds") == seeds
    assert opt("--dr-seeds") == dr and opt("--validation") == "64" and opt("--out") == out
    committed = os.path.join(os.path.dirname(__file__), "..", "docs", "results",
                             f"{name}-v64", "trials")
    have = sorted(int(f.split("-s")[1].split(".")[0]) for f in os.listdir(committed)
                  if f.startswith("c"))
    assert have == trials.parse_seeds(seeds)
    cfg = trials.TrialsConfig(PretrainConfig(n_clusters=int(opt("--clusters"))),
                              seeds=trials.parse_seeds(seeds),
                              dr_seeds=trials.parse_seeds(dr) if dr else ())
    assert cfg.bank.validation == 64


# --- ferl status ------------------------------------------------------------------

def _checkpoint(folder, name, steps, wall_time, fractions):
    from ferl_ctrl.rl import checkpoint

    meta = {"K": len(fractions), "steps": steps, "episodes": steps // 400,
            "active": list(range(len(fractions))), "env_steps": [steps] * len(fractions),
            "success": [False] * len(fractions), "best_fraction": fractions,
            "wall_time": wall_time, "seeds": list(range(len(fractions))),
            "config": {"total_steps": 600_000}}
    os.makedirs(folder, exist_ok=True)
    checkpoint.save(os.path.join(folder, name), ({}, json.dumps(meta)))


def test_status_reports_each_checkpoint(tmp_path, capsys):
    run = tmp_path / "run"
    _checkpoint(run / "checkpoints" / "g", "dr-agents0-2.ckpt", 120_000, 3600.0,
                [0.5, 0.75, 1.0])
    _checkpoint(run / "checkpoints" / "g", "dr-agents3-3.ckpt", 600_000, 7200.0, [-1.0])
    _small_bank(run / "banks" / "pendulum-c4-s0")
    out_json = tmp_path / "status.json"
    assert main(["status", str(run), "--json", str(out_json)]) == 0
    rows = capsys.readouterr().out.strip().splitlines()
    assert rows[-1] == f"finished banks (1): {os.path.join('banks', 'pendulum-c4-s0')}"
    rows = rows[:-2]
    assert len(rows) == 4, rows
    first = rows[2]
    # 120 000 steps in an hour, 480 000 to go: four more hours
    for needle in ("dr-agents0-2.ckpt", "3 (3 training)", "120 000 of 600 000 (20 %)",
                   "0.500 / 0.750 / 1.000", "60 min", "4.0 h"):
        assert needle in first, (needle, first)
    assert "finished" in rows[3] and "not evaluated yet" in rows[3]
    saved = json.loads(out_json.read_text())
    assert [r["env_steps"] for r in saved["checkpoints"]] == [[120_000] * 3, [600_000]]
    assert saved["finished_banks"] == [os.path.join("banks", "pendulum-c4-s0")]


def test_status_into_a_closed_pipe_ends_quietly_and_still_writes_its_json(tmp_path):
    """``ferl status DIR --json F | head``: the reader closing early is no traceback, and the
    JSON file is written before the table."""
    import subprocess
    import sys

    _checkpoint(tmp_path / "run", "dr-agents0-0.ckpt", 1000, 10.0, [0.5])
    out_json = tmp_path / "status.json"
    code = ("import sys; from ferl_ctrl.cli import main; "
            f"sys.exit(main(['status', {str(tmp_path / 'run')!r}, '--json', "
            f"{str(out_json)!r}]))")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()                     # before the child has printed anything
    err = proc.stderr.read().decode()
    proc.stderr.close()
    assert proc.wait(timeout=120) == 141, err
    assert "Traceback" not in err and "BrokenPipe" not in err, err
    assert json.loads(out_json.read_text())["checkpoints"][0]["env_steps"] == [1000]


def test_status_of_an_empty_or_missing_folder(tmp_path, capsys):
    assert main(["status", str(tmp_path)]) == 0
    assert capsys.readouterr().out.strip() == "no training checkpoints"
    assert main(["status", str(tmp_path / "nowhere")]) == 2
    _one_line_error(capsys, "nowhere", "existing folder")


# --- issue 30: train exit codes, evaluate's progress, tables and JSON --------------------

def _fake_training(monkeypatch, center_success):
    """Replace the training by a bank whose manifest says which centres swing up."""
    from ferl_ctrl.experiments import pretrain

    calls = []

    def fake(out_dir, config=None, executor="serial", checkpoint_dir=None, progress=True):
        calls.append(out_dir)
        _small_bank(out_dir)
        rows = [{"center": {"l": 6.0 + k, "m": 1.0}, "center_success": ok}
                for k, ok in enumerate(center_success)]
        pretrained.save(out_dir, pretrained.load("x", path=out_dir).bank,
                        pretrained.load("x", path=out_dir).partition,
                        {"name": "pendulum-c4", "algo": "lqr-like", "per_center": rows,
                         "success": [[ok] for ok in center_success]})
        return pretrained.load("pendulum-c4", path=out_dir)

    monkeypatch.setattr(pretrain, "train_pendulum_bank", fake)
    return calls


def test_train_with_failing_centres_exits_1_and_writes_nothing(monkeypatch, tmp_path, capsys):
    calls = _fake_training(monkeypatch, [True, False, True, False])
    out = tmp_path / "bank"
    assert main(["train", "--clusters", "4", "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("ferl: error: 2 of 4 policies fail their own centre"), err
    for needle in ("centre 1 (l = 7, m = 1)", "centre 3 (l = 9, m = 1)", "--keep-partial",
                   "--steps", "not written"):
        assert needle in err, (needle, err)
    assert not out.exists()                                 # no bank that looks usable
    assert not os.path.exists(calls[0])                     # nor the staging folder
    assert [p for p in os.listdir(tmp_path)] == []


def test_train_keep_partial_keeps_the_bank_and_exits_0(monkeypatch, tmp_path, capsys):
    _fake_training(monkeypatch, [True, False, True, True])
    out = tmp_path / "new" / "bank"                         # missing folders are made
    assert main(["train", "--clusters", "4", "--out", str(out), "--keep-partial"]) == 0
    text = capsys.readouterr().out
    assert "3/4 policies swing up their own centre" in text and "partial bank kept" in text
    pre = pretrained.load("pendulum-c4", path=out)
    assert len(pre.bank) == 4 and pre.manifest["per_center"][1]["center_success"] is False
    assert sorted(os.listdir(tmp_path)) == ["new"] and os.listdir(out.parent) == ["bank"]


def test_train_all_centres_pass_exits_0(monkeypatch, tmp_path, capsys):
    _fake_training(monkeypatch, [True] * 4)
    out = tmp_path / "bank"
    assert main(["train", "--clusters", "4", "--out", str(out)]) == 0
    assert "4/4 policies swing up their own centre -> " in capsys.readouterr().out
    assert (out / "manifest.json").is_file()


def test_tiny_real_training_fails_its_centres_and_exits_1(tmp_path, capsys):
    """The issue's case: a tiny ``ferl train`` that swings up no centre is an error."""
    out = tmp_path / "tiny"
    rc = main(["train", "--clusters", "2", "--steps", "1200", "--validation", "0",
               "--retries", "0", "--patience", "0", "--out", str(out)])
    assert rc == 1
    err = capsys.readouterr().err
    assert "2 of 2 policies fail their own centre" in err and "--keep-partial" in err
    assert not out.exists()


def test_evaluate_one_bank_table_progress_and_json(tmp_path, capsys):
    bank = _small_bank(tmp_path / "bank")
    out, target = tmp_path / "out", tmp_path / "s.json"
    assert main(["evaluate", str(bank), "--grid", "3", "--out", str(out),
                 "--json", str(target)]) == 0
    captured = capsys.readouterr()
    table = captured.out
    # the test conditions, stated with the table
    for needle in ("3 x 3 grid", "theta = pi", "20 s", "50 N m", "0.1 rad", "final 5 s",
                   "true parameters"):
        assert needle in table, (needle, table)
    # one bank: no trial statistics
    assert "| method (K = 4, one bank) | failure % | failed plants |" in table
    for word in ("trials", "quartiles", "p vs FERL", "median"):
        assert word not in table, (word, table)
    assert "of 9 |" in table
    # progress on stderr (a tqdm bar, one step per method)
    assert "9 plants" in captured.err and "rollout" in captured.err
    # figures: bars and the failure map, no box plot of one value per method
    files = sorted(os.listdir(out))
    assert "failures_bar.png" in files and "failure_map.png" in files
    assert "failures_box.png" not in files
    # JSON: one unit (fractions, said so), typed fields
    data = json.loads(target.read_text())
    assert data["config"]["estimate"] is None
    assert data["units"]["failure_rates"].startswith("fraction")
    assert data["n_trials"] == 1 and data["test_conditions"]["grid"] == [3, 3]
    tc = data["test_conditions"]
    assert (tc["duration_s"], tc["u_max_N_m"], tc["tol_rad"], tc["hold_s"]) == (20.0, 50.0, 0.1,
                                                                               5.0)
    assert tc["memberships"] == "true parameters" and tc["plants"] == 9
    for m, rates in data["failure_rates"].items():
        assert all(isinstance(r, float) and 0.0 <= r <= 1.0 for r in rates)
        assert data["failed_plants"][m] == [round(rates[0] * 9)]
        assert f"| {m} | {100 * rates[0]:.2f} | {data['failed_plants'][m][0]} of 9 |" in table


def test_failure_config_estimate_is_none_or_rls():
    from ferl_ctrl.experiments.failures import FailureConfig

    assert FailureConfig().estimate is None
    assert FailureConfig(estimate="true").estimate is None        # older JSON's spelling
    assert FailureConfig(estimate="rls").estimate == "rls"
    with pytest.raises(fc.FerlValueError, match="estimate .*None, 'rls'.* got 'guess'"):
        FailureConfig(estimate="guess")


def test_elapsed_ticker_reports_long_commands_and_stops_on_errors():
    """Silent reproduce commands get an elapsed-time line after 2 s; it stops with the block,
    also when the block raises, and a quick block writes nothing."""
    import io
    import time

    from ferl_ctrl.cli import TICKED, elapsed_ticker

    assert "time-varying" in TICKED and "trials-c10" not in TICKED
    out = io.StringIO()
    with elapsed_ticker("quick", after=0.5, stream=out):
        pass
    assert out.getvalue() == ""
    out = io.StringIO()
    with pytest.raises(RuntimeError):
        with elapsed_ticker("job", after=0.05, every=0.05, stream=out):
            time.sleep(0.3)
            raise RuntimeError("boom")
    lines = out.getvalue().splitlines()
    assert lines and all(line.startswith("job: running, ") for line in lines)
    n = len(lines)
    time.sleep(0.2)
    assert len(out.getvalue().splitlines()) == n          # stopped with the block


@pytest.mark.parametrize("runner", sorted(cli.RUNNERS))
def test_every_runner_answers_help_as_ferl_reproduce(runner, capsys):
    """``ferl reproduce RUNNER --help`` is the runner's own parser, named as ferl's."""
    with pytest.raises(SystemExit) as exc:
        main(["reproduce", runner, "--help"])
    assert exc.value.code == 0
    assert f"usage: ferl reproduce {runner}" in capsys.readouterr().out


@pytest.mark.parametrize("name, runner", [("hard-c10", "trials"), ("trials-c30", "trials"),
                                          ("slung-load", "slung-load"), ("costs", "costs"),
                                          ("slung-load-trials", "slung-load-trials"),
                                          ("validated-c10", "validated")])
def test_forwarded_names_show_their_runner_options(name, runner, capsys):
    assert name in cli.FORWARDED
    with pytest.raises(SystemExit) as exc:
        main(["reproduce", name, "--help"])
    assert exc.value.code == 0
    assert f"usage: ferl reproduce {runner}" in capsys.readouterr().out


@pytest.mark.parametrize("name", ["time-varying", "which-controller", "validated-c10"])
def test_a_named_result_refuses_unknown_options_before_any_work(name, capsys, monkeypatch):
    from ferl_ctrl.experiments import time_varying, validated

    def boom(*a, **k):
        raise AssertionError("work started")

    monkeypatch.setattr(time_varying, "reproduce", boom)
    monkeypatch.setattr(validated, "run_validated", boom)
    with pytest.raises(SystemExit) as exc:
        main(["reproduce", name, "--bogus", "1"])
    assert exc.value.code == 2
    assert "unrecognized arguments: --bogus" in capsys.readouterr().err


def test_the_reproduction_has_no_python_m_entry_points():
    """One command line: no module of ferl_ctrl.experiments runs as ``python -m``."""
    import pathlib

    root = pathlib.Path(cli.__file__).parent / "experiments"
    with_main = sorted(p.name for p in root.glob("*.py") if "__main__" in p.read_text())
    assert with_main == []
