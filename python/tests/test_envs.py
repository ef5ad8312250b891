"""The project's worlds as Gymnasium environments: registration, vector rewards, check_env."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import morl_logic
from morl_logic import MorlLogicEnv, World

NAMES = ["nav-5x5", "nav-12x12", "nav-20x20", "four-room", "resource-gathering"]


def test_every_world_is_registered():
    assert World.names() == NAMES
    assert morl_logic.WORLD_IDS == [f"morl_logic/{n}-v0" for n in NAMES]
    for i in morl_logic.WORLD_IDS:
        assert i in gym.registry


# The passive checker expects scalar rewards; these environments return vectors, as MO-Gymnasium's do.
@pytest.mark.filterwarnings("ignore:.*reward returned by `step\\(\\)` must be")
@pytest.mark.parametrize("name", NAMES)
def test_check_env(name):
    env = gym.make(f"morl_logic/{name}-v0")
    check_env(env.unwrapped, skip_render_check=True)
    check_env(MorlLogicEnv(name, obs="coords"), skip_render_check=True)


@pytest.mark.parametrize("name,k,horizon", [
    ("nav-5x5", 2, 15), ("nav-12x12", 3, 36), ("nav-20x20", 6, 60),
    ("four-room", None, 200), ("resource-gathering", None, 100),
])
def test_episodes_with_vector_rewards(name, k, horizon):
    kwargs = {} if k is None else {"objectives": k}
    env = gym.make(f"morl_logic/{name}-v0", **kwargs)
    k = k or 3
    assert env.unwrapped.reward_space.shape == (k,)
    assert env.unwrapped.reward_dim == k
    assert env.spec.max_episode_steps == horizon
    obs, info = env.reset(seed=3)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    rng = np.random.default_rng(0)
    steps, done = 0, False
    while not done:
        obs, r, terminated, truncated, info = env.step(int(rng.integers(env.action_space.n)))
        assert r.shape == (k,) and r.dtype == np.float32
        assert env.unwrapped.reward_space.contains(r)
        assert env.observation_space.contains(obs)
        steps += 1
        done = terminated or truncated
    assert steps <= horizon
    assert truncated == (steps == horizon and not terminated)


def test_seeds_fix_episodes():
    def episode(seed):
        env = gym.make("morl_logic/nav-12x12-v0", objectives=3)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for a in [0, 1, 2, 3] * 5:
            out.append(env.step(a)[1])
        return np.concatenate(out)

    np.testing.assert_array_equal(episode(7), episode(7))
    assert not np.array_equal(episode(7), episode(8))


def test_bad_arguments_are_clear_errors():
    with pytest.raises(ValueError, match="mountain"):
        MorlLogicEnv("mountain-car")
    with pytest.raises(ValueError, match="3"):
        gym.make("morl_logic/four-room-v0", objectives=2)
    with pytest.raises(ValueError, match="observation kind"):
        MorlLogicEnv("nav-5x5", obs="pixels")
    w = World("nav-5x5")
    with pytest.raises(RuntimeError, match="reset"):
        w.step(0)
    w.reset(0)
    with pytest.raises(ValueError, match="action 4"):
        w.step(4)
    with pytest.raises(ValueError, match="action -1"):
        w.step(-1)


def test_ansi_render_draws_the_agent():
    env = MorlLogicEnv("nav-5x5", render_mode="ansi")
    env.reset(seed=0)
    text = env.render()
    assert text.count("@") == 1 and len(text.splitlines()) == 5
    r, c = divmod(env.world.state, 5)
    assert text.splitlines()[r][c] == "@"
