"""One config per concept (issue 31, item 2): a bank's config holds its learner's config.

PretrainConfig and TrialsConfig declare no field of DDPGConfig or QLearningConfig; the
learner's settings travel as ``PretrainConfig.agent`` into training, into the DR trials and
into every recorded manifest (``pretrain["agent"]``), the committed ones included.
"""

import json
import os
from dataclasses import fields

import pytest

import ferl_ctrl as fc
from ferl_ctrl.experiments import train_cli, trials
from ferl_ctrl.experiments.pretrain import PretrainConfig

ROOT = os.path.join(os.path.dirname(__file__), "..")
LEARNER = {f.name for f in fields(fc.rl.DDPGConfig)} | \
    {f.name for f in fields(fc.rl.QLearningConfig)}


def test_no_bank_or_trial_field_redeclares_a_learner_field():
    assert LEARNER & {f.name for f in fields(PretrainConfig)} == set()
    assert LEARNER & {f.name for f in fields(trials.TrialsConfig)} == set()


def test_the_agent_is_the_learners_config_with_the_bank_defaults():
    assert PretrainConfig().agent == fc.rl.DDPGConfig()
    q = PretrainConfig(algo="qlearning").agent
    assert q == fc.rl.QLearningConfig(stop_on_success=False)
    given = fc.rl.DDPGConfig(total_steps=2000, seed=7, patience=0)
    assert PretrainConfig(agent=given).agent is given
    assert PretrainConfig(agent={"seed": 7}).agent == fc.rl.DDPGConfig(seed=7)
    with pytest.raises(fc.FerlValueError, match="agent must be a DDPGConfig.*got int"):
        PretrainConfig(agent=3)
    with pytest.raises(fc.FerlValueError, match="bins is not a field of DDPGConfig.*"
                                                 "algo='qlearning'"):
        PretrainConfig(agent={"bins": [9, 9]})


def test_a_dr_trial_gets_the_ensembles_agent_with_k_times_its_steps():
    bank = PretrainConfig(n_clusters=4, validation=3, fcm_seed=2, u_max=40.0,
                          agent={"total_steps": 1200, "success_margin": 0.5, "budget": "pooled",
                                 "actor_lr": 3e-4})
    cfg = trials.TrialsConfig(bank, seeds=(0,), dr_seeds=(3,))
    dr = trials._pretrain_config(cfg, "dr", 3)
    assert dr.agent == fc.rl.DDPGConfig(total_steps=4800, success_margin=0.5, budget="agent",
                                        actor_lr=3e-4, seed=3)
    assert (dr.n_clusters, dr.validation, dr.fcm_seed, dr.u_max) == (2, 12, 2, 40.0)
    assert trials._pretrain_config(cfg, "ferl", 5) == bank.with_agent(seed=5)


def test_the_command_line_fills_the_agent(tmp_path):
    import argparse

    ap = argparse.ArgumentParser()
    banks = train_cli.add_bank_options(ap, "n_clusters", *train_cli.TRAINING)
    agent = train_cli.add_agent_options(ap, *train_cli.AGENT, "seed")
    args = ap.parse_args(["--clusters", "3", "--steps", "1200", "--seed", "4",
                          "--budget", "pooled"])
    cfg = train_cli.bank_config(args, banks, agent)
    assert cfg.n_clusters == 3
    assert cfg.agent == fc.rl.DDPGConfig(total_steps=1200, seed=4, budget="pooled")
    args = ap.parse_args(["--algo", "qlearning", "--steps", "800", "--q-option", "n_actions=5"])
    cfg = train_cli.bank_config(args, banks, agent)
    assert cfg.agent == fc.rl.QLearningConfig(total_steps=800, n_actions=5,
                                              stop_on_success=False)
    args = ap.parse_args(["--algo", "qlearning", "--budget", "pooled"])
    with pytest.raises(fc.FerlValueError, match="budget is not a field of QLearningConfig"):
        train_cli.bank_config(args, banks, agent)


def _pretrain_dicts(obj):
    if isinstance(obj, dict):
        for k, v in obj.items():
            if k == "pretrain" and isinstance(v, dict):
                yield v
            yield from _pretrain_dicts(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from _pretrain_dicts(v)


def test_every_committed_bank_record_nests_its_learner_settings():
    """benchmarks/migrate_manifests.py has moved the old flat keys; new files write them so."""
    seen = 0
    for top in (os.path.join(ROOT, "docs", "results"), os.path.join(ROOT, "models")):
        for base, _, files in os.walk(top):
            for name in files:
                if not name.endswith(".json"):
                    continue
                with open(os.path.join(base, name), encoding="utf-8") as fh:
                    text = fh.read()
                if '"pretrain"' not in text:
                    continue
                for pre in _pretrain_dicts(json.loads(text)):
                    seen += 1
                    where = os.path.relpath(os.path.join(base, name), ROOT)
                    assert "agent" in pre, where
                    assert not (set(pre) - {"agent"}) & LEARNER, where
                    assert "qlearning" not in pre, where
    assert seen >= 100
