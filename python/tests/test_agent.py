"""A trained agent from Python: loading, acting, policies and the CLI's exact scores."""

import numpy as np
import pytest

from conftest import query_json
from morl_logic import Agent, SpecError

SPECS = ["o1 >= .8 & o3 <= .6", "o2 >= 1 & o3", "(o3 >= .9 | o3 <= 0)", "!o1"]


KINDS = {"curriculum": "logic", "sf-gpi": "sf-gpi"}


@pytest.fixture(scope="module", params=sorted(KINDS))
def agent_file(request, quick_agent):
    """Each kind of agent of `zero-shot --quick`: the curriculum (logic) agent and the
    successor-feature GPI agent, in the same run folder."""
    return quick_agent.parent / f"{request.param}.ckpt"


@pytest.fixture(scope="module")
def agent(agent_file):
    return Agent.load(agent_file)


def test_loaded_agent_describes_itself(agent, agent_file):
    assert agent.label == agent_file.stem
    assert agent.kind == KINDS[agent_file.stem]
    assert agent.world == "nav-5x5"
    assert agent.objectives == 3
    assert agent.n_actions == 4
    assert agent.n_cells == 25 == agent.n_states
    assert len(agent.map_rows) == 5
    assert agent.step > 0


@pytest.mark.parametrize("spec", SPECS)
def test_score_equals_the_cli(agent, agent_file, spec):
    cli = query_json(agent_file, spec, episodes=20, seed=3)
    ours = agent.score(spec, episodes=20, seed=3)
    assert ours == cli


def test_policy_act_and_q_values_agree(agent):
    for spec in SPECS:
        policy = agent.policy(spec)
        assert policy.shape == (25,) and policy.dtype == np.int64
        for cell in range(25):
            obs = agent.observation(cell)
            assert obs.shape == (agent.obs_dim,)
            q = agent.q_values(obs, spec)
            assert q.shape == (4,) and q.dtype == np.float32
            np.testing.assert_array_equal(q, agent.q_values(cell, spec))
            assert agent.act(obs, spec) == int(np.argmax(q))
            assert agent.act(cell, spec) == policy[cell]
        assert agent.policy_arrows(spec).splitlines() == agent.score(spec, episodes=1)["policy_arrows"]


def test_bad_specs_and_observations(agent):
    with pytest.raises(SpecError, match="o4"):
        agent.policy("o4")
    with pytest.raises(SpecError, match="1.5"):
        agent.act(0, "o1 >= 1.5")
    # Any constant in [0, 1] is read by value, off the tenths grid too.
    assert 0 <= agent.act(0, "o1 >= .55") < 4
    with pytest.raises(ValueError, match="outside"):
        agent.act(25, "o1")
    with pytest.raises(ValueError, match="values"):
        agent.q_values(np.zeros(3), "o1")


def test_corrupt_and_foreign_files_raise_value_error(quick_agent, tmp_path):
    good = quick_agent.read_bytes()
    cases = {
        "missing.ckpt": None,
        "empty.ckpt": b"",
        "text.ckpt": b"hello, world\n" * 10,
        "truncated-meta.ckpt": good[:40],
        "truncated-body.ckpt": good[: len(good) // 2],
        "short-by-one.ckpt": good[:-1],
        "bad-length.ckpt": good[:8] + (2**62).to_bytes(8, "little") + good[16:],
        "trailing.ckpt": good + b"x",
    }
    rng = np.random.default_rng(0)
    for i in range(12):
        b = bytearray(good)
        for at in rng.integers(16, len(b), size=8):
            b[at] ^= 0xFF
        cases[f"flipped-{i}.ckpt"] = bytes(b)
    for name, data in cases.items():
        path = tmp_path / name
        if data is not None:
            path.write_bytes(data)
        # Agent files carry CRC-32 checksums (agent::agentfile): every flip is caught.
        with pytest.raises(ValueError) as e:
            Agent.load(path)
        assert str(path) in str(e.value), (name, e.value)
    with pytest.raises(ValueError, match="not a morl-logic agent file"):
        Agent.load(tmp_path / "text.ckpt")


def test_agent_acts_in_its_gymnasium_world(agent):
    import gymnasium as gym

    import morl_logic  # noqa: F401

    spec = "o2 >= 1 & o3"
    env = gym.make(f"morl_logic/{agent.world}-v0", objectives=agent.objectives, obs=agent.obs)
    policy = agent.policy(spec)
    obs, info = env.reset(seed=0)
    done = False
    while not done:
        action = agent.act(obs, spec)
        assert action == policy[info["state"]]
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated


@pytest.fixture(scope="module")
def port_run(tmp_path_factory):
    """The run folder of `zero-shot --quick --env resource-gathering`."""
    from conftest import run_cli

    out = tmp_path_factory.mktemp("zs-rg")
    run_cli("zero-shot", "--quick", "--env", "resource-gathering", "--out", str(out))
    return out


@pytest.fixture(scope="module", params=sorted(KINDS))
def port_agent_file(request, port_run):
    """Each kind of agent of that run (curriculum, sf-gpi)."""
    return port_run / "checkpoints" / f"{request.param}.ckpt"


def test_an_agent_of_a_port_answers_as_the_cli(port_agent_file):
    import gymnasium as gym

    import morl_logic  # noqa: F401

    agent = Agent.load(port_agent_file)
    assert agent.world == "resource-gathering" and agent.objectives == 3
    assert agent.kind == KINDS[port_agent_file.stem]
    assert "resource-gathering" in repr(agent)
    spec = "o1 & !o3"
    ours = agent.score(spec, episodes=5, seed=2)
    assert ours == query_json(port_agent_file, spec, episodes=5, seed=2)
    assert ours["env"] == "resource-gathering" and ours["reached_states"] >= 1
    assert all(set(s) == {"observation", "action", "reward", "terminated"} for s in ours["likely_path"])
    # The policy has an action on each state it reaches (-1 elsewhere); acting in the world's
    # Gymnasium environment from its start follows it.
    policy = agent.policy(spec)
    assert policy.shape == (agent.n_states,) and policy.dtype == np.int64
    assert (policy >= 0).sum() == ours["reached_states"]
    env = gym.make(f"morl_logic/{agent.world}-v0", obs=agent.obs)
    obs, info = env.reset(seed=0)
    done = False
    while not done:
        action = agent.act(obs, spec)
        assert action == policy[info["state"]] == agent.act(info["state"], spec)
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    # What only a map of cells has is refused by name.
    for what in ("n_cells", "map_rows"):
        with pytest.raises(ValueError, match="resource-gathering"):
            getattr(agent, what)
    with pytest.raises(ValueError, match="port"):
        agent.policy_arrows(spec)
    with pytest.raises(ValueError, match="outside"):
        agent.act(agent.n_states, spec)


def test_shipped_agents_load_by_name():
    import json
    from pathlib import Path

    names = Agent.shipped()
    assert "12x12-o3" in names
    manifest = json.loads((Path(__file__).parents[2] / "assets/agents/agents.json").read_text())
    entry = next(a for a in manifest["agents"] if a["name"] == "12x12-o3")
    agent = Agent.load("12x12-o3")
    assert agent.world == "nav-12x12" and agent.step == entry["steps"]
    first = entry["test_specs"][0]
    assert abs(agent.score(first["spec"], episodes=1)["normalised"] - first["normalised"]) < 1e-6
    with pytest.raises(ValueError, match="shipped: .*12x12-o3"):
        Agent.load("no-such-agent")
