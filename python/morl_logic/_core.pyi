"""Type stubs of morl_logic._core, the Rust extension (import from ``morl_logic``)."""

from os import PathLike
from typing import Any, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

__version__: str

class SpecError(ValueError):
    """A specification that does not parse (or cannot be encoded).

    ``str(err)`` is the CLI's caret diagnostic.
    """

    span: Optional[tuple[int, int]]
    """The first problem's ``(start, end)`` byte offsets into ``source``."""
    spans: list[tuple[int, int]]
    """Every problem's byte offsets, in source order."""
    messages: list[str]
    """Every problem's one-line message."""
    source: str
    """The text that was parsed."""

class Spec:
    """A specification over objectives ``o1``, ``o2``, …: ``Spec("o2 >= 1 & o3", objectives=3)``.

    A bad text raises ``SpecError``; with ``objectives=k``, objectives beyond ``o{k}`` too.
    """

    def __init__(self, text: str, objectives: Optional[int] = None) -> None: ...
    def eval(self, r: Sequence[float]) -> float:
        """The value on one reward vector (components in [0, 1])."""
    def eval_batch(self, rewards: npt.ArrayLike) -> npt.NDArray[np.float32]:
        """The value on every row of a ``(n, k)`` float array with entries in [0, 1]; shape ``(n,)``."""
    @property
    def text(self) -> str:
        """The text as typed."""
    @property
    def objectives(self) -> Optional[int]:
        """The objective count the spec was parsed for, or None."""
    @property
    def max_objective(self) -> int:
        """The highest objective number the spec reads."""
    @property
    def tokens(self) -> list[str]:
        """The encoder's tokens of the text as typed (as ``experiments spec check`` prints them)."""
    def __str__(self) -> str:
        """The canonical text."""
    def __eq__(self, other: object) -> bool: ...
    def __hash__(self) -> int: ...

class World:
    """One of the built-in worlds: ``World("nav-12x12", objectives=3, obs="one-hot")``."""

    def __init__(self, name: str, objectives: Optional[int] = None, obs: str = "one-hot") -> None: ...
    @staticmethod
    def names() -> list[str]:
        """The names of the built-in worlds."""
    @property
    def name(self) -> str: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def n_actions(self) -> int: ...
    @property
    def n_objectives(self) -> int: ...
    @property
    def horizon(self) -> int:
        """The time limit in steps."""
    @property
    def objective_names(self) -> list[str]: ...
    @property
    def n_states(self) -> int:
        """The number of states of the exact model."""
    @property
    def state(self) -> int:
        """The current state of the exact model (a navigation grid's cell ``row * N + col``)."""
    @property
    def map_rows(self) -> Optional[list[str]]:
        """A navigation grid's map rows (``.`` plain, ``#`` road, ``H`` hazard), else None."""
    def reset(self, seed: Optional[int] = None) -> npt.NDArray[np.float32]:
        """Starts an episode (``seed`` reseeds first); returns the observation."""
    def step(
        self, action: int
    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32], bool, bool]:
        """Returns ``(observation, reward_vector, terminated, truncated)``."""

class Agent:
    """A trained agent loaded from an agent file (``experiments zero-shot``'s ``.ckpt``): a logic
    agent, or a successor-feature GPI agent (``sf-gpi.ckpt``)."""

    @staticmethod
    def load(path: Union[str, PathLike[str]]) -> "Agent":
        """Loads an agent file, or a shipped agent by name (``Agent.load("12x12-o3")``); a
        missing, corrupt or foreign file raises ``ValueError``."""
    @staticmethod
    def shipped() -> list[str]:
        """The names of the shipped agents (``assets/agents`` of the source tree the package was
        built from, or ``$MORL_ASSETS/agents``)."""
    @property
    def kind(self) -> str:
        """The agent's kind: ``logic`` or ``sf-gpi``."""
    @property
    def label(self) -> str:
        """The agent's label (``curriculum``, ``no-curriculum``, ``sf-gpi``, …)."""
    @property
    def step(self) -> int:
        """Environment steps trained."""
    @property
    def world(self) -> str:
        """The world it was trained in (``nav-12x12``, ``four-room``, ``resource-gathering``)."""
    @property
    def objectives(self) -> int: ...
    @property
    def n_actions(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def n_states(self) -> int:
        """The number of states of its world's exact model (the length of ``policy``)."""
    @property
    def n_cells(self) -> int:
        """The number of cells of a navigation grid's map (``ValueError`` in a port)."""
    @property
    def obs(self) -> str:
        """Its observation kind, ``one-hot`` or ``coords`` (the ``obs=`` of its environment)."""
    @property
    def map_rows(self) -> list[str]:
        """The navigation map it was trained on (``ValueError`` in a port)."""
    def observation(self, state: int) -> npt.NDArray[np.float32]:
        """The observation of a state (a grid's cell), as the agent's environment gives it."""
    def q_values(self, observation: Union[int, npt.ArrayLike], spec: Union[Spec, str]) -> npt.NDArray[np.float32]:
        """Q-values of every action (``float32``, shape ``(n_actions,)``) at an observation (or
        state); a successor-feature agent's GPI values."""
    def act(self, observation: Union[int, npt.ArrayLike], spec: Union[Spec, str]) -> int:
        """The greedy action at an observation (or state) under ``spec``."""
    def policy(self, spec: Union[Spec, str]) -> npt.NDArray[np.int64]:
        """The greedy action of every state it reaches (``int64``, shape ``(n_states,)``, -1
        where it never is; on a navigation grid every cell)."""
    def policy_arrows(self, spec: Union[Spec, str]) -> str:
        """The greedy policy drawn on a navigation map as arrows (as ``experiments query``
        prints it; ``ValueError`` in a port)."""
    def score(self, spec: Union[Spec, str], episodes: int = 100, seed: int = 0) -> dict[str, Any]:
        """Exact figures of the greedy policy, as ``experiments query --json`` prints them:
        ``spec``, ``agent_step``, ``exact``, ``normalised``, ``sampled``, ``optimum``, ``random``,
        then on a navigation grid ``policy`` and ``policy_arrows``, in a port ``env``,
        ``reached_states`` and ``likely_path``."""
