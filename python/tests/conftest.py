"""Shared fixtures: the repository, the `routh` command line, the bundled
models, and the generated code's values (`generated/examples/values.rs`)."""

import csv
import io
import json
import pathlib
import subprocess

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
MODELS = sorted((ROOT / "models").glob("*.model")) + sorted((ROOT / "models" / "classic").glob("*.model"))


def model_id(path: pathlib.Path) -> str:
    return path.stem


def cargo(*args: str) -> str:
    """Runs cargo in the workspace and returns its standard output."""
    done = subprocess.run(["cargo", *args], cwd=ROOT, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"cargo {' '.join(args)} failed:\n{done.stderr}")
    return done.stdout


@pytest.fixture(scope="session")
def executables():
    """The test build's executables by target name: what the README's test
    command builds (`cargo test --workspace`, which also builds examples),
    so after it this is a no-op. The same features as the tests, so nothing
    is rebuilt for another feature set; the paths come from cargo itself,
    never a stale install."""
    out = cargo("test", "--workspace", "--no-run", "--message-format=json", "-q")
    found = {}
    for line in out.splitlines():
        try:
            message = json.loads(line)
        except ValueError:
            continue
        target = message.get("target", {})
        # The program itself, not its unit-test harness (also a `bin`).
        is_test = message.get("profile", {}).get("test", False)
        if message.get("reason") == "compiler-artifact" and message.get("executable") and not is_test:
            kinds = target.get("kind", [])
            if "bin" in kinds or "example" in kinds:
                found[target["name"]] = message["executable"]
    return found


@pytest.fixture(scope="session")
def cli(executables):
    """A function running the `routh` command line: (status, stdout,
    stderr)."""
    exe = executables["routh"]

    def run(*args: str, check: bool = True):
        done = subprocess.run([exe, *map(str, args)], cwd=ROOT, capture_output=True, text=True)
        if check and done.returncode != 0:
            raise AssertionError(f"routh {' '.join(map(str, args))} failed ({done.returncode}):\n{done.stderr}")
        return done.returncode, done.stdout, done.stderr

    return run


def read_csv(text: str):
    rows = list(csv.reader(io.StringIO(text)))
    return rows[0], np.array([[float(v) for v in r] for r in rows[1:]])


@pytest.fixture(scope="session")
def generated_values(executables):
    """The generated code's right-hand sides, connections and curvatures
    at pseudo-random points (seed 7, 5 points per model)."""
    done = subprocess.run([executables["values"], "7", "5"], cwd=ROOT, capture_output=True, text=True, check=True)
    return json.loads(done.stdout)
