"""SpecReward on MO-Gymnasium's environments and on ours."""

import gymnasium as gym
import numpy as np
import pytest

import morl_logic  # noqa: F401  (registers the worlds)
from morl_logic import Spec, SpecError, SpecReward

mo_gym = pytest.importorskip("mo_gymnasium")


@pytest.mark.parametrize("env_id,spec", [
    ("four-room-v0", "o1 | o2 >= 1 & !o3"),
    ("resource-gathering-v0", "o2 >= .5 | o3 & o1 >= 1"),
])
def test_random_policy_scalar_is_the_spec_of_the_normalised_vector(env_id, spec):
    env = SpecReward(mo_gym.make(env_id), spec)
    space = env.unwrapped.reward_space
    s = Spec(spec, objectives=3)
    env.action_space.seed(1)
    nonzero = 0
    for episode in range(5):
        env.reset(seed=episode)
        done = False
        while not done:
            _, r, terminated, truncated, info = env.step(env.action_space.sample())
            v = np.asarray(info["vector_reward"], dtype=np.float64)
            z = (v - space.low) / (space.high - space.low)
            np.testing.assert_allclose(info["normalized_reward"], z, atol=1e-6)
            assert isinstance(r, float)
            assert r == s.eval(info["normalized_reward"])
            assert info["spec"] == str(s)
            nonzero += r != 0
            done = terminated or truncated
    assert nonzero > 0, "a random policy should meet the spec at least once in 5 episodes"


def test_set_spec_and_bounds():
    env = SpecReward(mo_gym.make("resource-gathering-v0"), "o1")
    env.reset(seed=0)
    env.set_spec(Spec("!o1"))
    _, r, *_, info = env.step(0)
    assert info["spec"] == "!o1"
    assert r == pytest.approx(1.0 - float(info["normalized_reward"][0]))
    assert env.spec.id == "resource-gathering-v0"  # Gymnasium's EnvSpec is untouched
    assert str(env.reward_spec) == "!o1"
    env = SpecReward(mo_gym.make("resource-gathering-v0"), "o2", low=[-1, 0, 0], high=1)
    np.testing.assert_array_equal(env.reward_high, [1, 1, 1])


def test_clear_errors():
    with pytest.raises(SpecError, match="o4"):
        SpecReward(mo_gym.make("four-room-v0"), "o1 & o4")
    with pytest.raises(ValueError, match="infinite"):
        SpecReward(mo_gym.make("four-room-v0"), "o1", high=np.inf)
    with pytest.raises(ValueError, match="high"):
        SpecReward(mo_gym.make("four-room-v0"), "o1", low=1, high=0)
    with pytest.raises(ValueError, match="2 values"):
        SpecReward(mo_gym.make("four-room-v0"), "o1", low=[0, 0])
    with pytest.raises(ValueError, match="reward_space"):
        SpecReward(gym.make("CartPole-v1"), "o1")
    env = SpecReward(mo_gym.make("resource-gathering-v0"), "o1", low=0, high=1)
    with pytest.raises(ValueError, match="outside its bounds"):
        env.normalise([-1.0, 0.0, 0.0])


def test_wraps_our_worlds():
    env = SpecReward(gym.make("morl_logic/nav-12x12-v0", objectives=3), "o2 >= 1 & o3")
    env.reset(seed=0)
    for _ in range(36):
        _, r, terminated, truncated, info = env.step(3)
        assert r == Spec("o2 >= 1 & o3").eval(info["vector_reward"])
    assert truncated and not terminated


def test_bounds_without_a_reward_space():
    class Plain(gym.Env):
        observation_space = gym.spaces.Discrete(1)
        action_space = gym.spaces.Discrete(1)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            return 0, {}

        def step(self, action):
            return 0, np.array([5.0, -2.0]), True, False, {}

    env = SpecReward(Plain(), "o1 & !o2", low=[0, -4], high=10)
    env.reset(seed=0)
    _, r, *_, info = env.step(0)
    np.testing.assert_allclose(info["normalized_reward"], [0.5, 2 / 14])
    assert r == pytest.approx(0.5)
