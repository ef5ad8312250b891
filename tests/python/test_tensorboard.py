"""The live TensorBoard event files of a run, read back with TensorBoard's own event loader and
checked against the run's metrics.csv (the source of truth they are a view of).

Run by `.ci/run` in its venv: `MORL_EXPERIMENTS=target/release/experiments pytest tests/python`.
"""

import csv
import os
import math
import statistics
import subprocess
from collections import defaultdict
from pathlib import Path

import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

ROOT = Path(__file__).resolve().parents[2]
BINARY = Path(os.environ.get("MORL_EXPERIMENTS", ROOT / "target" / "release" / "experiments"))


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    if not BINARY.exists():
        pytest.fail(f"{BINARY} not built: run `cargo build --release -p experiments` first")
    out = tmp_path_factory.mktemp("tb") / "zero-shot"
    subprocess.run(
        [str(BINARY), "zero-shot", "--quick", "--seed", "3", "--out", str(out)],
        check=True,
        capture_output=True,
    )
    return out


def load(folder: Path) -> EventAccumulator:
    acc = EventAccumulator(str(folder), size_guidance={"scalars": 0})
    acc.Reload()
    return acc


def test_one_event_folder_per_agent(run):
    folders = sorted(p.name for p in (run / "events").iterdir())
    # --quick trains 2 baselines in chunks of 1, and the successor-feature agent.
    assert folders == [
        "baselines-1-s3",
        "baselines-2-s3",
        "curriculum-s3",
        "no-curriculum-s3",
        "sf-gpi-s3",
    ]


@pytest.mark.parametrize("agent", ["curriculum", "sf-gpi"])
def test_evaluations_match_metrics_csv(run, agent):
    rows = defaultdict(list)
    with open(run / "metrics.csv", newline="") as f:
        for r in csv.DictReader(f):
            rows[(r["agent"], int(r["step"]))].append(r)
    acc = load(run / "events" / f"{agent}-s3")
    means = {e.step: e.value for e in acc.Scalars("eval/normalised_mean")}
    medians = {e.step: e.value for e in acc.Scalars("eval/normalised_median")}
    exact = {e.step: e.value for e in acc.Scalars("eval/exact_mean")}
    steps = sorted(s for (a, s) in rows if a == agent)
    assert sorted(means) == steps and len(steps) >= 2
    for step in steps:
        norm = [float(r["normalised"]) for r in rows[(agent, step)]]
        assert means[step] == pytest.approx(statistics.fmean(norm), abs=1e-5)
        assert medians[step] == pytest.approx(statistics.median(norm), abs=1e-5)
        ex = [float(r["exact"]) for r in rows[(agent, step)]]
        assert exact[step] == pytest.approx(statistics.fmean(ex), rel=1e-5)


def test_training_signals_have_cleanrl_names(run):
    acc = load(run / "events" / "curriculum-s3")
    tags = set(acc.Tags()["scalars"])
    for tag in [
        "charts/epsilon",
        "charts/learning_rate",
        "charts/SPS",
        "losses/td_loss",
        "losses/q_values",
        "curriculum/max_len",
        "charts/episodic_return",
    ]:
        assert tag in tags, (tag, sorted(tags))
    eps = [e.value for e in acc.Scalars("charts/epsilon")]
    assert all(0.0 <= v <= 1.0 for v in eps) and eps[0] >= eps[-1]
    steps = [e.step for e in acc.Scalars("losses/td_loss")]
    assert steps == sorted(steps) and all(s % 250 == 0 for s in steps)
    # Mean Q(s, a): finite, and within what returns in [0, 1] per step allow.
    qs = [e.value for e in acc.Scalars("losses/q_values")]
    assert qs and all(math.isfinite(v) and abs(v) < 100.0 for v in qs), qs
