"""The README's short script runs and shows what it claims."""

import pathlib
import re


def test_readme_script_runs(capsys):
    text = (pathlib.Path(__file__).resolve().parents[1] / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) == 1
    exec(compile(blocks[0], "README.md", "exec"), {"__name__": "readme"})  # noqa: S102
    out = capsys.readouterr().out
    # the rate prints rounded, as a percentage with its count: "1.00 % (16 of 1600)"
    found = re.search(r"FERL failure rate: ([0-9.]+) % \((\d+) of 1600\)", out)
    assert found, out
    rate, count = float(found.group(1)), int(found.group(2))
    assert 0.0 <= rate < 10.0 and abs(rate - 100 * count / 1600) < 0.006
    final = float(re.search(r"final \|theta\|: ([0-9.e-]+)", out).group(1))
    assert final < 0.1
