"""Shared fixtures: one Simulator per test session where the config allows it."""

import json
import subprocess
import sys

import pytest

from marta.sim import SimConfig, Simulator


@pytest.fixture(scope="session")
def sim() -> Simulator:
    return Simulator(SimConfig())


#: A stepping genome inside Table 6 bounds (falls within seconds; fine for short tests).
GENOME = {
    "T": 0.8,
    "D_plus": 0.1,
    "A_plvP": -0.15,
    "O_plvP": 0.12,
    "A_plvR": 0.06,
    "t2_plvR": 0.0,
    "C_knP": -0.3,
    "O_knP": -0.25,
    "t2_knP": 0.0,
}


@pytest.fixture()
def genome_file(tmp_path):
    """`GENOME` as a JSON file."""
    g = dict(GENOME)
    p = tmp_path / "g.json"
    p.write_text(json.dumps(g))
    return p


def run_cli(*args: str, check: bool = False) -> subprocess.CompletedProcess:
    """Run `marta` in a subprocess (the real console entry point)."""
    r = subprocess.run(
        [sys.executable, "-m", "marta.cli", *args], capture_output=True, text=True, timeout=600
    )
    if check and r.returncode != 0:
        raise AssertionError(f"marta {' '.join(args)} -> {r.returncode}\n{r.stderr}")
    return r
