"""Scalarise an MO-Gymnasium environment with a logical spec and run a random policy.

    pip install ./python mo-gymnasium
    python examples/python/spec_reward_random.py [--env four-room-v0] [--spec "o1 | o2 >= 1 & !o3"]

Prints, per episode, the spec's return and the summed normalised reward vector.
"""

import argparse

import mo_gymnasium as mo_gym
import numpy as np

from morl_logic import SpecReward


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="resource-gathering-v0", help="an MO-Gymnasium environment id")
    p.add_argument("--spec", default="o2 >= .5 | o3 & o1 >= 1", help="a spec over o1 … ok")
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()

    env = SpecReward(mo_gym.make(a.env), a.spec)
    print(f"{a.env}: rewards normalised from {env.reward_low} .. {env.reward_high}")
    print(f"spec: {env.reward_spec}")
    env.action_space.seed(a.seed)
    for episode in range(a.episodes):
        env.reset(seed=a.seed + episode)
        total, vector, steps, done = 0.0, 0.0, 0, False
        while not done:
            _, r, terminated, truncated, info = env.step(env.action_space.sample())
            total += r
            vector = vector + info["normalized_reward"]
            steps += 1
            done = terminated or truncated
        print(f"episode {episode}: {steps:3d} steps, spec return {total:6.2f}, "
              f"normalised vector sum {np.round(vector, 2)}")


if __name__ == "__main__":
    main()
