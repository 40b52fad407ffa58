"""The README's tour must run as printed (a README that lies is a defect)."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_tour_runs(capsys):
    code = re.search(r"```python\n(.*?)```", README.read_text(), re.S).group(1)
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    r = namespace["r"]
    assert 1.0 < r.lower <= r.upper < 1.01 * r.lower          # the printed claims
    assert abs(namespace["T"].poles(**r.destabilizing).real.max()) < 1e-6
    mu = namespace["mu"]
    assert 0 < mu.lower <= mu.upper
    assert "BlockStructure([[-1, 0], [-1, 0]])" in capsys.readouterr().out
