"""Ray executor gives the same policies as the serial one (extra 'ray').

``test_ray_cluster_equals_serial`` trains on an already running Ray instance
found with ``ray_address="auto"`` (CI starts one with ``ray start --head
--num-cpus 2 --include-dashboard=false``); without Ray, or without a running
instance, it skips -- and fails instead under ``FERL_REQUIRE_EXTRAS=ray``
(see ``tests/conftest.py``).

``test_ray_local_instance_equals_serial`` starts its own local instance, which
takes tens of seconds (minutes on a loaded machine): marked slow, run with
``pytest -m slow tests/test_rl_ray.py``.
"""

import os

import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum
from ferl_ctrl.rl import DDPGConfig

pytestmark = pytest.mark.ray

CENTERS = np.array([[6.0, 0.5], [8.0, 2.5]])
X = np.array([[np.pi, 0.0], [0.3, -0.1]])


def _ray():
    return pytest.importorskip("ray", reason="ray is not installed (extra 'ray')")


def _task_and_config():
    task = pendulum.swingup_task(steps=20, success_time=0.5)
    return task, DDPGConfig(total_steps=60, learning_starts=20, batch_size=8)


def _assert_same(ray_result, serial_result):
    (bank, report), (sbank, sreport) = ray_result, serial_result
    assert len(bank) == len(sbank) == len(CENTERS)
    np.testing.assert_array_equal(report.seeds, sreport.seeds)
    np.testing.assert_array_equal(report.chosen, sreport.chosen)
    np.testing.assert_allclose(bank.act(X), sbank.act(X), rtol=1e-5, atol=1e-5)


def _running_cluster(ray, address):
    """Skip unless a Ray instance is reachable at ``address`` (never start one)."""
    try:
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    except ConnectionError as exc:
        pytest.skip(f"no running Ray instance at address={address!r} "
                    f"(start one with `ray start --head`): {exc}")
    finally:
        if ray.is_initialized():
            ray.shutdown()


def test_ray_cluster_equals_serial():
    ray = _ray()
    address = os.environ.get("FERL_RAY_ADDRESS", "auto")
    _running_cluster(ray, address)
    task, cfg = _task_and_config()
    serial = fc.train_policies(task, CENTERS, config=cfg, seeds_per_center=2, progress=False)
    assert not ray.is_initialized()
    try:
        # train_policies itself connects (ray.init(address=ray_address)) to the running instance
        result = fc.train_policies(task, CENTERS, config=cfg, seeds_per_center=2,
                                   executor="ray", n_workers=2, ray_address=address,
                                   progress=False)
        assert ray.is_initialized()
        assert ray.cluster_resources().get("CPU", 0) >= 1
    finally:
        ray.shutdown()
    _assert_same(result, serial)


@pytest.mark.slow
def test_ray_local_instance_equals_serial():
    ray = _ray()
    task, cfg = _task_and_config()
    serial = fc.train_policies(task, CENTERS, config=cfg, seeds_per_center=2, progress=False)
    # address="local": a new instance even if another one runs on this machine
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        result = fc.train_policies(task, CENTERS, config=cfg, seeds_per_center=2,
                                   executor="ray", n_workers=2, progress=False)
    finally:
        ray.shutdown()
    _assert_same(result, serial)
