#!/usr/bin/env python3
"""Records MO-Gymnasium episodes as JSON fixtures for morl-env's port tests.

How to run (from the repository root; CI does NOT run this script, it only replays the
committed fixtures in crates/morl-env/tests/mo_gymnasium.rs):

    python3 -m venv /tmp/venv-mogym
    /tmp/venv-mogym/bin/pip install mo-gymnasium==1.3.2
    /tmp/venv-mogym/bin/python scripts/record_mo_gymnasium.py

It writes tests/fixtures/four_room.json and tests/fixtures/resource_gathering.json. Each file
holds the environment id, the package versions, the registered time limit and a list of
episodes; an episode has its reset seed, the policy that chose its actions, the first
observation, its steps (observation before, action, raw reward vector, next observation,
terminated, truncated) and how it ended ("terminated", "truncated"). Episodes run until
terminated or truncated by Gymnasium's TimeLimit wrapper (made by `mo_gymnasium.make`).

Which episodes are recorded (everything is seeded, so a rerun writes the same files given the
same package versions):

* four-room-v0: episodes with env seeds 0..5 take uniformly random actions from
  `numpy.random.default_rng(1000 + seed)`. Random play almost never reaches the goal within 200
  steps, so episodes with seeds 6 and 7 follow a scripted policy: with probability 0.8 a move
  along a shortest path to the goal G (breadth-first search over free cells), else a random
  action (same generator). Those reach the goal and terminate.
* resource-gathering-v0: random episodes (actions from `default_rng(1000 + seed)`, env seed
  `seed`, which also drives the enemy's 0.1 kill draw) for seeds 0..7, then further seeds are
  scanned in increasing order and the first episode of each missing ending kind is added:
  killed by an enemy, home with gold or gem (a positive reward), home with nothing, truncated
  at 100 steps.
"""

import collections
import json
import os

import gymnasium
import mo_gymnasium as mo_gym
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "tests", "fixtures")


def ints(a):
    return [int(x) for x in a]


def floats(a):
    return [float(x) for x in a]


def run_episode(env, seed, choose):
    """Runs one episode; `choose(obs)` returns the action."""
    obs, _ = env.reset(seed=seed)
    start = ints(obs)
    steps = []
    while True:
        action = int(choose(obs))
        nxt, reward, terminated, truncated, _ = env.step(action)
        steps.append(
            {
                "obs": ints(obs),
                "action": action,
                "reward": floats(reward),
                "next_obs": ints(nxt),
                "terminated": bool(terminated),
                "truncated": bool(truncated),
            }
        )
        obs = nxt
        if terminated or truncated:
            break
    end = "terminated" if steps[-1]["terminated"] else "truncated"
    return {"seed": seed, "start_obs": start, "steps": steps, "end": end}


def goal_distances(fr):
    """Breadth-first distances to four-room's goal over free cells (flags do not matter)."""
    dist = {fr.goal: 0}
    queue = collections.deque([fr.goal])
    while queue:
        r, c = queue.popleft()
        for dr, dc in ((0, -1), (-1, 0), (0, 1), (1, 0)):
            n = (r + dr, c + dc)
            if 0 <= n[0] < fr.height and 0 <= n[1] < fr.width and n not in fr.occupied and n not in dist:
                dist[n] = dist[(r, c)] + 1
                queue.append(n)
    return dist


def four_room():
    env = mo_gym.make("four-room-v0")
    fr = env.unwrapped
    dist = goal_distances(fr)
    # FourRoom's actions: 0 left, 1 up, 2 right, 3 down.
    moves = {0: (0, -1), 1: (-1, 0), 2: (0, 1), 3: (1, 0)}
    episodes = []
    for seed in range(8):
        rng = np.random.default_rng(1000 + seed)
        if seed < 6:
            ep = run_episode(env, seed, lambda obs: rng.integers(4))
            ep["policy"] = "uniform random"
        else:

            def towards_goal(obs):
                if rng.random() >= 0.8:
                    return rng.integers(4)
                r, c = int(obs[0]), int(obs[1])
                best = [a for a, (dr, dc) in moves.items() if dist.get((r + dr, c + dc), 10**9) < dist[(r, c)]]
                return best[int(rng.integers(len(best)))]

            ep = run_episode(env, seed, towards_goal)
            ep["policy"] = "shortest path to the goal with probability 0.8, else uniform random"
        episodes.append(ep)
    return env, episodes


def rg_kind(ep):
    last = ep["steps"][-1]
    if not last["terminated"]:
        return "truncated"
    if last["reward"][0] < 0:
        return "enemy"
    if last["reward"][1] > 0 or last["reward"][2] > 0:
        return "home with resources"
    return "home empty"


def resource_gathering():
    env = mo_gym.make("resource-gathering-v0")

    def random_episode(seed):
        rng = np.random.default_rng(1000 + seed)
        ep = run_episode(env, seed, lambda obs: rng.integers(4))
        ep["policy"] = "uniform random"
        return ep

    episodes = [random_episode(s) for s in range(8)]
    wanted = ["enemy", "home with resources", "home empty", "truncated"]
    seed = 8
    while any(k not in {rg_kind(e) for e in episodes} for k in wanted) and seed < 100000:
        ep = random_episode(seed)
        if rg_kind(ep) not in {rg_kind(e) for e in episodes}:
            episodes.append(ep)
        seed += 1
    for e in episodes:
        e["kind"] = rg_kind(e)
    return env, episodes


def write(name, env, episodes):
    data = {
        "env": env.spec.id,
        "mo_gymnasium": mo_gym.__version__,
        "gymnasium": gymnasium.__version__,
        "numpy": np.__version__,
        "max_episode_steps": env.spec.max_episode_steps,
        "episodes": episodes,
    }
    os.makedirs(OUT, exist_ok=True)
    path = os.path.join(OUT, name)
    with open(path, "w") as f:
        # One step per line keeps the files small and diffable.
        f.write("{\n")
        for key in ("env", "mo_gymnasium", "gymnasium", "numpy", "max_episode_steps"):
            f.write(f"  {json.dumps(key)}: {json.dumps(data[key])},\n")
        f.write('  "episodes": [\n')
        for i, ep in enumerate(episodes):
            head = {k: v for k, v in ep.items() if k != "steps"}
            f.write("    " + json.dumps(head)[:-1] + ', "steps": [\n')
            lines = ["      " + json.dumps(s, separators=(",", ":")) for s in ep["steps"]]
            f.write(",\n".join(lines))
            f.write("\n    ]}" + ("," if i + 1 < len(episodes) else "") + "\n")
        f.write("  ]\n}\n")
    json.load(open(path))  # the file parses
    ends = collections.Counter(ep.get("kind", ep["end"]) for ep in episodes)
    print(f"{path}: {len(episodes)} episodes, {sum(len(e['steps']) for e in episodes)} steps, ends {dict(ends)}")


if __name__ == "__main__":
    write("four_room.json", *four_room())
    write("resource_gathering.json", *resource_gathering())
