"""A pendulum bank of tabular Q-learning policies, trained by the bank builder (issue 11)."""

import numpy as np

import ferl_ctrl as fc
from ferl_ctrl import pretrained
from ferl_ctrl.experiments.pretrain import PretrainConfig, train_pendulum_bank
from ferl_ctrl.experiments.train_cli import main


def test_qlearning_bank_is_tabular_and_recorded(tmp_path):
    cfg = PretrainConfig(n_clusters=2, algo="qlearning", validation=2, grid=6, retries=0,
                         agent={"total_steps": 800, "bins": [9, 7], "n_actions": 3})
    pre = train_pendulum_bank(tmp_path / "bank", cfg, progress=False)
    again = pretrained.load("bank", path=tmp_path / "bank")
    assert again.manifest["algo"] == "qlearning"
    agent = again.manifest["pretrain"]["agent"]
    assert (agent["bins"], agent["n_actions"], agent["total_steps"]) == ([9, 7], 3, 800)
    assert again.manifest["config"]["stop_on_success"] is False       # best table kept
    assert len(again.bank) == 2 and again.partition.n_clusters == 2
    for pol in again.bank:
        assert isinstance(pol, fc.TabularPolicy)
        assert pol.q_table.shape == (9, 7, 3)
    # three torque levels in [-u_max, u_max]: every action is one of them
    a = pre.bank.act(np.array([[np.pi, 0.0], [0.05, -0.2], [1.0, 2.0]]))
    assert set(np.unique(a)) <= {-50.0, 0.0, 50.0}
    assert again.manifest["env_steps_total"] == 2 * 800


def test_command_line_trains_a_qlearning_bank(tmp_path, capsys):
    out = tmp_path / "q"
    assert main(["--clusters", "2", "--algo", "qlearning", "--steps", "800", "--validation",
                 "1", "--retries", "0", "--q-option", "bins=[8,8]", "--q-option",
                 "n_actions=3", "--keep-partial", "--out", str(out)]) == 0
    pre = pretrained.load("q", path=out)
    assert pre.manifest["algo"] == "qlearning"
    assert pre.bank[0].q_table.shape == (8, 8, 3)
    assert "policies swing up their own centre" in capsys.readouterr().out
