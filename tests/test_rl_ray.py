"""Ray executor gives the same policies as the serial one (extra 'ray').

Marked slow: starting a local Ray cluster takes tens of seconds (minutes on a
loaded machine).  Run with ``pytest -m slow tests/test_rl_ray.py``.
"""

import numpy as np
import pytest

import ferl_ctrl as fc
from ferl_ctrl.models import pendulum
from ferl_ctrl.rl import DDPGConfig

CENTERS = np.array([[6.0, 0.5], [8.0, 2.5]])


@pytest.mark.slow
def test_ray_equals_serial():
    ray = pytest.importorskip("ray", reason="ray is not installed (extra 'ray')")
    task = pendulum.swingup_task(steps=20, success_time=0.5)
    cfg = DDPGConfig(total_steps=60, learning_starts=20, batch_size=8)
    serial = fc.train_policies(task, CENTERS, config=cfg, seeds_per_centre=2, progress=False)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        bank, report = fc.train_policies(task, CENTERS, config=cfg, seeds_per_centre=2,
                                         executor="ray", n_workers=2, progress=False)
    finally:
        ray.shutdown()
    np.testing.assert_array_equal(report.seeds, serial[1].seeds)
    x = np.array([[np.pi, 0.0], [0.3, -0.1]])
    np.testing.assert_allclose(bank.act(x), serial[0].act(x), rtol=1e-5, atol=1e-5)
