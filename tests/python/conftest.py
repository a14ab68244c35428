"""Shared fixtures of the Python tests (run by ctest, label `python`; docs/python.md).

The environment gives the built package (PYTHONPATH=<build>/python), the mlsr binary
(MLSR_BINARY) and the source tree (MLSR_SOURCE_DIR), as the C++ suites have them.
"""

import json
import os
import subprocess

import pytest

SOURCE = os.environ.get("MLSR_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
BINARY = os.environ.get("MLSR_BINARY", "mlsr")


def experiment(name):
    return os.path.join(SOURCE, "experiments", name)


def run_cli(*args, check=True):
    """Runs the mlsr binary; returns (exit code, stdout, stderr)."""
    p = subprocess.run([BINARY, *args], capture_output=True, text=True, timeout=600)
    if check and p.returncode != 0:
        raise AssertionError(f"mlsr {' '.join(args)} exited {p.returncode}: {p.stderr}")
    return p.returncode, p.stdout, p.stderr


def cli_json(*args):
    return json.loads(run_cli(*args, "--json")[1])


@pytest.fixture(scope="session")
def carpark1d():
    import mlsr
    return mlsr.Problem.from_file(experiment("carpark1d.toml"))


@pytest.fixture(scope="session")
def carpark1d_policy(carpark1d):
    import mlsr
    return mlsr.synthesize(carpark1d, threads=2)
