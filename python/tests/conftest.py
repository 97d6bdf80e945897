"""Shared fixtures: the repository, the `routh` command line, the bundled
models, and the generated code's values (`generated/examples/values.rs`)."""

import csv
import io
import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
MODELS = sorted((ROOT / "models").glob("*.model")) + sorted((ROOT / "models" / "classic").glob("*.model"))
TARGET = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))


def model_id(path: pathlib.Path) -> str:
    return path.stem


def cargo(*args: str) -> str:
    """Runs cargo in the workspace (incremental: the test command has
    built everything it needs) and returns its standard output."""
    done = subprocess.run(["cargo", *args], cwd=ROOT, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"cargo {' '.join(args)} failed:\n{done.stderr}")
    return done.stdout


@pytest.fixture(scope="session")
def cli():
    """A function running the `routh` command line: (status, stdout,
    stderr). Built from this checkout, never a stale install."""
    cargo("build", "-q", "-p", "routh-cli")
    exe = TARGET / "debug" / "routh"

    def run(*args: str, check: bool = True):
        done = subprocess.run([str(exe), *map(str, args)], cwd=ROOT, capture_output=True, text=True)
        if check and done.returncode != 0:
            raise AssertionError(f"routh {' '.join(map(str, args))} failed ({done.returncode}):\n{done.stderr}")
        return done.returncode, done.stdout, done.stderr

    return run


def read_csv(text: str):
    rows = list(csv.reader(io.StringIO(text)))
    return rows[0], np.array([[float(v) for v in r] for r in rows[1:]])


@pytest.fixture(scope="session")
def generated_values():
    """The generated code's right-hand sides, connections and curvatures
    at pseudo-random points (seed 7, 5 points per model)."""
    return json.loads(cargo("run", "-q", "-p", "generated", "--example", "values", "--", "7", "5"))
