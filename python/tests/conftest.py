"""Shared fixtures: the repository root, the `experiments` CLI, and a quick trained agent."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def experiments_cmd() -> list:
    """The `experiments` CLI: $MORL_EXPERIMENTS (a built binary) or `cargo run --release`."""
    exe = os.environ.get("MORL_EXPERIMENTS")
    if exe:
        return [exe]
    if shutil.which("cargo") is None:
        pytest.skip("needs the experiments CLI: set MORL_EXPERIMENTS or install cargo")
    return ["cargo", "run", "--release", "--quiet", "-p", "experiments", "--"]


def run_cli(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    """Runs the CLI in the repository root and returns the finished process."""
    proc = subprocess.run(
        experiments_cmd() + list(args), cwd=ROOT, capture_output=True, text=True, timeout=1800
    )
    if check and proc.returncode != 0:
        raise AssertionError(f"experiments {' '.join(args)} failed ({proc.returncode}):\n{proc.stderr}")
    return proc


@pytest.fixture(scope="session")
def cli():
    """Runs the experiments CLI: `cli("query", ...)`."""
    return run_cli


@pytest.fixture(scope="session")
def quick_agent(tmp_path_factory) -> Path:
    """The curriculum agent of `experiments zero-shot --quick` (trained once per session)."""
    out = tmp_path_factory.mktemp("zero-shot-quick")
    run_cli("zero-shot", "--quick", "--seed", "0", "--out", str(out))
    path = out / "checkpoints" / "curriculum.ckpt"
    assert path.is_file(), f"zero-shot --quick wrote no {path}"
    return path


def query_json(path: Path, spec: str, episodes: int = 100, seed: int = 0) -> dict:
    """`experiments query --json` of an agent file and a spec."""
    proc = run_cli(
        "query", "--agent", str(path), spec, "--json",
        "--episodes", str(episodes), "--seed", str(seed),
    )
    return json.loads(proc.stdout)
