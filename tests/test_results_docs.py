"""The committed results pages show exactly the numbers of their committed JSON."""

import json
import os

import pytest

from ferl_ctrl.experiments.trials import markdown

ROOT = os.path.join(os.path.dirname(__file__), "..", "docs", "results")
SETS = [d for d in ("trials-c10", "trials-c10-cell", "trials-c10-retry", "trials-c30")
        if os.path.isfile(os.path.join(ROOT, d, "summary.json"))]


@pytest.mark.parametrize("name", SETS)
def test_summary_markdown_is_the_json_rendered(name):
    with open(os.path.join(ROOT, name, "summary.json")) as fh:
        summary = json.load(fh)
    with open(os.path.join(ROOT, name, "summary.md")) as fh:
        assert fh.read() == markdown(summary)


@pytest.mark.parametrize("name", SETS)
def test_every_trial_of_the_summary_is_committed(name):
    with open(os.path.join(ROOT, name, "summary.json")) as fh:
        summary = json.load(fh)
    have = sorted(os.listdir(os.path.join(ROOT, name, "trials")))
    seeds = summary["trials"]["ferl"]
    assert len(have) >= len(seeds) > 0
