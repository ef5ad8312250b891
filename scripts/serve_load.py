#!/usr/bin/env python3
"""Load check of the playground's API: starts `experiments serve` on a free port with the 20x20
agents, sends N `POST /api/query` requests, C at a time, and prints the latency percentiles.

    python3 scripts/serve_load.py [--experiments target/release/experiments] [--n 500] [--concurrency 16]

The queries are each 20x20 agent's recorded test specs (assets/agents/agents.json), cycled. Each
distinct query is first asked once, untimed (the server then holds the exact optimum of each
world and spec in its cache, the condition of the issue's latency target); the N timed requests
follow. Every request must be answered with 200 and the
same numbers as the first answer to the same (agent, spec). Standard library only.
"""

import argparse
import concurrent.futures
import json
import re
import statistics
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def start(exe: str, agents: list) -> tuple:
    args = [exe, "serve", "--port", "0"]
    for a in agents:
        args += ["--agent", a]
    proc = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for line in proc.stdout:
        m = re.search(r"listening on (http://\S+)", line)
        if m:
            return proc, m.group(1).rstrip("/")
    proc.kill()
    sys.exit(f"the server printed no address: {proc.stderr.read()}")


def query(url: str, agent: str, spec: str) -> tuple:
    body = json.dumps({"agent": agent, "spec": spec}).encode()
    req = urllib.request.Request(url + "/api/query", data=body, headers={"Content-Type": "application/json"})
    t0 = time.perf_counter()
    with urllib.request.urlopen(req, timeout=60) as r:
        status, answer = r.status, json.loads(r.read())
    return status, answer, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--experiments", default=str(ROOT / "target/release/experiments"))
    ap.add_argument("--n", type=int, default=500)
    ap.add_argument("--concurrency", type=int, default=16)
    a = ap.parse_args()
    manifest = json.loads((ROOT / "assets/agents/agents.json").read_text())
    agents = [x for x in manifest["agents"] if x["env"] == "nav-20x20"]
    work = []
    for x in agents:
        for s in x["test_specs"]:
            work.append((x["name"], s["spec"]))
    proc, url = start(a.experiments, [x["name"] for x in agents])
    try:
        jobs = [work[i % len(work)] for i in range(a.n)]
        first = {}
        for agent, spec in work:
            status, answer, _ = query(url, agent, spec)
            assert status == 200, (agent, spec, status)
            first[(agent, spec)] = {k: answer[k] for k in ("exact", "optimum", "random", "normalised", "policy")}
        latencies = []
        t0 = time.perf_counter()
        with concurrent.futures.ThreadPoolExecutor(a.concurrency) as pool:
            for (agent, spec), (status, answer, dt) in zip(jobs, pool.map(lambda j: query(url, *j), jobs)):
                assert status == 200, (agent, spec, status)
                key = (agent, spec)
                numbers = {k: answer[k] for k in ("exact", "optimum", "random", "normalised", "policy")}
                assert first.setdefault(key, numbers) == numbers, f"{key}: answers differ"
                latencies.append(dt)
        wall = time.perf_counter() - t0
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    ms = sorted(x * 1000 for x in latencies)
    q = statistics.quantiles(ms, n=100)
    print(json.dumps({
        "requests": len(ms), "concurrency": a.concurrency, "agents": [x["name"] for x in agents],
        "distinct_queries": len(first), "all_answered": True, "wall_s": round(wall, 2),
        "p50_ms": round(q[49], 1), "p95_ms": round(q[94], 1), "max_ms": round(ms[-1], 1),
        "requests_per_s": round(len(ms) / wall, 1),
    }))


if __name__ == "__main__":
    main()
