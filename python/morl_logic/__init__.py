"""morl_logic: logical specifications of objectives for multi-objective RL, from Python.

- ``Spec``: the spec language (``Spec("o2 >= 1 & o3")``, ``.eval``, ``.eval_batch``, ``.tokens``);
  a bad text raises ``SpecError`` with the CLI's caret diagnostic and ``.span``.
- ``SpecReward``: scalarise any MO-Gymnasium environment with a spec (like ``LinearReward``).
- The project's worlds as Gymnasium environments, registered on import:
  ``gymnasium.make("morl_logic/nav-12x12-v0", objectives=3)``, also ``nav-5x5``, ``nav-20x20``,
  ``four-room``, ``resource-gathering`` (``MorlLogicEnv``, ``WORLD_IDS``).
- ``Agent.load(path)``: a trained logic agent (``.ckpt`` of ``experiments zero-shot``): ``act``,
  ``policy``, ``q_values``, ``score`` with the exact figures of ``experiments query``.
"""

from ._core import Agent, Spec, SpecError, World, __version__
from .envs import MorlLogicEnv, register_worlds
from .wrappers import SpecReward

#: The Gymnasium ids of the registered worlds (``morl_logic/<name>-v0``).
WORLD_IDS = register_worlds()

__all__ = [
    "Agent",
    "MorlLogicEnv",
    "Spec",
    "SpecError",
    "SpecReward",
    "World",
    "WORLD_IDS",
    "__version__",
    "register_worlds",
]
