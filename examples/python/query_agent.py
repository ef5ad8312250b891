"""Query a trained agent: its exact score under a spec and its greedy policy as arrows.

    cargo run --release -p experiments -- zero-shot --quick --out runs/zs-quick
    pip install ./python
    python examples/python/query_agent.py runs/zs-quick/checkpoints/curriculum.ckpt "o1 >= .8 & o3 <= .6"

The figures are those of `experiments query --json` for the same agent and spec.
"""

import argparse

import gymnasium as gym

import morl_logic


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("agent", help="an agent file (checkpoints/*.ckpt of a zero-shot run)")
    p.add_argument("spec", nargs="?", default="o2 >= 1 & o3")
    a = p.parse_args()

    agent = morl_logic.Agent.load(a.agent)
    print(agent)
    s = agent.score(a.spec)
    print(f"spec:       {s['spec']}")
    print(f"exact:      {s['exact']:.4f}")
    print(f"optimum:    {s['optimum']:.4f}")
    print(f"random:     {s['random']:.4f}")
    print(f"normalised: {s['normalised']:.4f}  (1 = optimal, 0 = random)")
    print("greedy policy:")
    print(agent.policy_arrows(a.spec))

    # The same agent acting in its world through Gymnasium for one episode.
    env = gym.make(f"morl_logic/{agent.world}-v0", objectives=agent.objectives, obs=agent.obs)
    spec = morl_logic.Spec(a.spec, objectives=agent.objectives)
    obs, _ = env.reset(seed=0)
    ret, done = 0.0, False
    while not done:
        obs, r, terminated, truncated, _ = env.step(agent.act(obs, spec))
        ret += spec.eval(r)
        done = terminated or truncated
    print(f"one episode in {agent.world}: spec return {ret:.2f}")


if __name__ == "__main__":
    main()
