"""The project's worlds as Gymnasium environments with vector rewards, in MO-Gymnasium's style.

``MorlLogicEnv`` is a thin Python class over the Rust core (``morl_logic._core.World``): PyO3
classes cannot subclass ``gymnasium.Env``. Importing ``morl_logic`` registers every world as
``morl_logic/<name>-v0`` (``register_worlds``), so that::

    env = gymnasium.make("morl_logic/nav-12x12-v0", objectives=3)
"""

from __future__ import annotations

from typing import Any, Optional

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ._core import World

#: The namespace of the registered environment ids.
NAMESPACE = "morl_logic"


class MorlLogicEnv(gym.Env):
    """One of morl-logic's worlds: ``MorlLogicEnv("nav-12x12", objectives=3)``.

    Args:
        world: a name of ``World.names()``: ``nav-5x5``, ``nav-12x12``, ``nav-20x20`` (the
            navigation grids), ``four-room``, ``resource-gathering`` (exact ports of
            MO-Gymnasium 1.3.2's ``four-room-v0`` and ``resource-gathering-v0``).
        objectives: the number of objectives of a navigation grid (1 to 6, default 3: the first
            ``objectives`` of road, hazard, right, up, centre row, centre column); the ports
            have 3 and refuse another count.
        obs: ``"one-hot"`` (the position one-hot, then any item flags) or ``"coords"`` (the
            normalised position, then the flags).
        render_mode: ``None`` or ``"ansi"`` (navigation grids: the map with the agent as ``@``).

    ``step`` returns the reward VECTOR (``float32``, shape ``(objectives,)``, every component in
    [0, 1]; resource-gathering's already min-max normalised) as MO-Gymnasium does, and
    ``reward_space`` describes it. Observations are ``float32`` vectors in [0, 1] (MO-Gymnasium's
    own observations of the ports differ: these are the ones the Rust agent learns from).
    ``info["state"]`` is the state of the world's exact model (a navigation grid's cell
    ``row * N + col``: the index into ``Agent.policy``).
    """

    metadata = {"render_modes": ["ansi"]}

    def __init__(
        self,
        world: str = "nav-12x12",
        objectives: Optional[int] = None,
        obs: str = "one-hot",
        render_mode: Optional[str] = None,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode {render_mode!r} is not supported (expected None or 'ansi')"
            )
        self.world = World(world, objectives=objectives, obs=obs)
        self.render_mode = render_mode
        k = self.world.n_objectives
        self.observation_space = spaces.Box(0.0, 1.0, shape=(self.world.obs_dim,), dtype=np.float32)
        self.action_space = spaces.Discrete(self.world.n_actions)
        self.reward_space = spaces.Box(0.0, 1.0, shape=(k,), dtype=np.float32)
        self.reward_dim = k
        self.objective_names = list(self.world.objective_names)
        self._seeded = False

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[dict] = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Starts an episode. A ``seed`` reseeds the world's random stream (the same seed gives
        the same episode for the same actions); without one, the first reset draws a seed from
        ``self.np_random`` and later resets continue the stream."""
        super().reset(seed=seed)
        if seed is not None:
            rust_seed = int(seed)
        elif not self._seeded:
            rust_seed = int(self.np_random.integers(0, 2**63 - 1))
        else:
            rust_seed = None
        self._seeded = True
        obs = self.world.reset(rust_seed)
        return obs, {"state": self.world.state}

    def step(self, action) -> tuple[np.ndarray, np.ndarray, bool, bool, dict[str, Any]]:
        """Takes ``action``; returns ``(observation, reward_vector, terminated, truncated, info)``."""
        obs, reward, terminated, truncated = self.world.step(int(action))
        return obs, reward, terminated, truncated, {"state": self.world.state}

    def render(self) -> Optional[str]:
        """With ``render_mode="ansi"``: the navigation map with the agent as ``@`` (other worlds:
        their name and state)."""
        if self.render_mode != "ansi":
            return None
        rows = self.world.map_rows
        if rows is None:
            return f"{self.world.name} state {self.world.state}\n"
        n = len(rows)
        r, c = divmod(self.world.state, n)
        grid = [list(row) for row in rows]
        grid[r][c] = "@"
        return "".join("".join(row) + "\n" for row in grid)


def env_id(world: str) -> str:
    """The registered id of ``world``: ``morl_logic/<world>-v0``."""
    return f"{NAMESPACE}/{world}-v0"


def register_worlds() -> list[str]:
    """Registers every world of ``World.names()`` with Gymnasium (once); returns their ids.

    Gymnasium's passive environment checker is disabled in the registration because it expects
    scalar rewards (as for MO-Gymnasium's environments); ``gymnasium.utils.env_checker.check_env``
    passes on the environment itself.
    """
    ids = []
    for name in World.names():
        i = env_id(name)
        ids.append(i)
        if i in gym.registry:
            continue
        gym.register(
            id=i,
            entry_point="morl_logic.envs:MorlLogicEnv",
            kwargs={"world": name},
            max_episode_steps=World(name).horizon,
            disable_env_checker=True,
        )
    return ids
