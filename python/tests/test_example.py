"""The worked example in docs/ runs headless and draws its figures."""

import os
import re
import subprocess
import sys

from conftest import ROOT


def test_the_docs_example_runs_and_draws(tmp_path):
    env = {**os.environ, "MPLBACKEND": "Agg"}
    done = subprocess.run(
        [sys.executable, str(ROOT / "docs" / "python_example.py"), str(tmp_path)],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
    )
    assert done.returncode == 0, done.stderr
    for name in ("beanie_heading.png", "purcell_curvature.png"):
        png = tmp_path / name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000, name
    # The heading is steered to zero and Lambda is conserved, for each gain.
    drifts = [float(d) for d in re.findall(r"Lambda drift ([0-9.e+-]+)", done.stdout)]
    headings = [float(h) for h in re.findall(r"final heading ([0-9.e+-]+) rad", done.stdout)]
    assert len(drifts) == 3 and max(drifts) < 1e-7, done.stdout
    assert len(headings) == 4 and max(map(abs, headings)) < 0.01, done.stdout


def test_the_readme_python_example_runs():
    """The README's Python block, as a user pastes it, from the
    repository root."""
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Python: `import routh`", 1)[1]
    block = section.split("```python\n", 1)[1].split("```", 1)[0]
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        scope = {}
        exec(compile(block, "README.md", "exec"), scope)
    finally:
        os.chdir(cwd)
    assert scope["run"]["x"].shape == (201,)
    assert scope["A"].shape == (3, 1)
    assert scope["rep"]["parameters"]["m"] == 2.0
