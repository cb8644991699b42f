"""The example of docs/python.md runs as written (from the source tree)."""
import contextlib
import io
import os
import re

from conftest import SOURCE_DIR


def test_the_documented_example_runs():
    text = (SOURCE_DIR / "docs" / "python.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    out = io.StringIO()
    cwd = os.getcwd()
    try:
        os.chdir(SOURCE_DIR)
        with contextlib.redirect_stdout(out):
            exec(compile(code, "docs/python.md", "exec"), {})
    finally:
        os.chdir(cwd)
    lines = out.getvalue().split("\n")
    assert lines[0].startswith("9 ")
    assert float(lines[1]) < 5.0  # the EKF flew the formation onto its targets
    assert float(lines[2]) > 0.0
