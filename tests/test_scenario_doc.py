"""docs/SCENARIOS.md's Python examples run as a user would paste them: in a folder of their
own, outside the repository, beside a robot.py and world.py of their own."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_scenario_pages_examples_run_outside_the_repository(tmp_path):
    blocks = re.findall(r"^```python\n(.*?)^```", (ROOT / "docs" / "SCENARIOS.md").read_text(),
                        re.S | re.M)
    assert len(blocks) >= 2
    for name in ("robot", "world"):
        (tmp_path / f"{name}.py").write_text("MINE = True\n")
    script = tmp_path / "example.py"
    script.write_text("\n".join(blocks))
    done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True,
                          text=True, timeout=240)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["corridor", "2", "200"]
    assert (tmp_path / "my.toml").is_file() and (tmp_path / "corridor.toml").is_file()
