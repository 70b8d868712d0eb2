"""docs/API.md's example runs and prints what the page says it prints.

Each ```python block runs in order in one namespace, in a scratch folder; the ```text block
right after it is what it must print (a block without one must print nothing).
``python tests/test_api_doc.py --write`` puts the actual outputs into the page instead.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "API.md"
BLOCK = re.compile(r"```python\n(.*?)```\n(?:\n```text\n(.*?)```\n)?", re.S)


def run_blocks(text: str, folder: Path) -> list[tuple[re.Match, str]]:
    """Each python block of ``text`` with what it printed, run in ``folder``."""
    namespace: dict = {"__name__": "__api_doc__"}
    outputs = []
    previous = os.getcwd()
    os.chdir(folder)
    try:
        for match in BLOCK.finditer(text):
            printed = io.StringIO()
            with contextlib.redirect_stdout(printed):
                exec(compile(match.group(1), f"{DOC.name} block", "exec"), namespace)
            outputs.append((match, printed.getvalue()))
    finally:
        os.chdir(previous)
    return outputs


def test_the_api_page_prints_what_it_says(tmp_path):
    text = DOC.read_text()
    outputs = run_blocks(text, tmp_path)
    assert len(outputs) >= 8
    for match, printed in outputs:
        expected = match.group(2) or ""
        assert printed == expected, (
            f"docs/API.md: the block\n{match.group(1)}printed\n{printed}\ninstead of\n"
            f"{expected}(python tests/test_api_doc.py --write rewrites the page)")


def write() -> None:
    text = DOC.read_text()
    with tempfile.TemporaryDirectory() as folder:
        outputs = run_blocks(text, Path(folder))
    parts, last = [], 0
    for match, printed in outputs:
        parts += [text[last:match.start()], f"```python\n{match.group(1)}```\n"]
        if printed:
            parts.append(f"\n```text\n{printed}```\n")
        last = match.end()
    DOC.write_text("".join(parts) + text[last:])


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python tests/test_api_doc.py --write")
    sys.path.insert(0, str(ROOT))
    write()
