"""Test-suite wide hooks: the random-order seed; optional extras that must not be skipped.

With pytest-randomly (``dev`` extra) the tests run in random order; its header
line with the seed is hidden by ``-q``, so the seed is also printed in the
summary, with the option that repeats the order.

Tests that need an optional extra carry its marker (``ray``, ``sb3``,
``onnx``; registered in ``pyproject.toml``) and skip when the extra is not
installed, so the default run (README's test command) needs none of them.

``FERL_REQUIRE_EXTRAS=ray,sb3,onnx`` (CI's extras environment; ``1`` or
``all`` means all three) turns that around for the listed extras: a skipped
test marked with one of them is reported as a failure, and the session fails
unless at least one test of every listed extra ran and passed (so a file that
was skipped whole at import, or a marker deselected by mistake, is noticed).
"""

import os

import pytest

EXTRAS = ("ray", "sb3", "onnx")


def _required_extras():
    raw = os.environ.get("FERL_REQUIRE_EXTRAS", "").strip().lower()
    if raw in ("", "0", "no", "false"):
        return ()
    if raw in ("1", "all", "yes", "true"):
        return EXTRAS
    names = tuple(n.strip() for n in raw.split(",") if n.strip())
    unknown = sorted(set(names) - set(EXTRAS))
    if unknown:
        raise pytest.UsageError(f"FERL_REQUIRE_EXTRAS: unknown extra(s) {unknown}; "
                                f"known: {', '.join(EXTRAS)}")
    return names


REQUIRED = _required_extras()
_passed = dict.fromkeys(REQUIRED, 0)


def _extras_of(item):
    return list(dict.fromkeys(m.name for m in item.iter_markers() if m.name in REQUIRED))


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    if not REQUIRED:
        return
    extras = _extras_of(item)
    if not extras:
        return
    rep = outcome.get_result()
    if rep.skipped and not hasattr(rep, "wasxfail"):
        reason = rep.longrepr[2] if isinstance(rep.longrepr, tuple) else str(rep.longrepr)
        rep.outcome = "failed"
        rep.longrepr = (f"skipped, but FERL_REQUIRE_EXTRAS requires extra(s) "
                        f"{', '.join(extras)}: {reason}")
    elif rep.when == "call" and rep.passed:
        # counted in pytest_runtest_logreport, which under pytest-xdist also runs in the
        # controller with the workers' (serialised) reports
        rep.user_properties.append(("ferl_extras_passed", ",".join(extras)))


def pytest_runtest_logreport(report):
    if not REQUIRED or report.when != "call":
        return
    for key, value in report.user_properties:
        if key == "ferl_extras_passed":
            for name in value.split(","):
                _passed[name] += 1


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    if not config.pluginmanager.hasplugin("randomly"):
        return
    seed = getattr(config.option, "randomly_seed", None)
    if isinstance(seed, int):
        terminalreporter.write_line(f"random test order: repeat it with -p randomly "
                                    f"--randomly-seed={seed}")


def pytest_sessionfinish(session, exitstatus):
    if not REQUIRED or hasattr(session.config, "workerinput"):
        return   # nothing required, or an xdist worker (the controller checks)
    missing = [name for name in REQUIRED if _passed[name] == 0]
    if missing:
        tr = session.config.pluginmanager.get_plugin("terminalreporter")
        msg = (f"FERL_REQUIRE_EXTRAS: no test of extra(s) {', '.join(missing)} ran and "
               f"passed (deselected, or the test file was skipped at import?)")
        if tr is not None:
            tr.ensure_newline()
            tr.write_line(msg, red=True, bold=True)
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


@pytest.fixture
def torch_one_thread():
    """One torch thread for the test (direct ``train_episode()`` calls bypass ``run()``,
    which sets ``config.threads``); the previous count is restored after it."""
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)
