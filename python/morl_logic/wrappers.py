"""``SpecReward``: scalarise any multi-objective Gymnasium environment with a logical spec, in the
style of MO-Gymnasium's ``LinearReward`` (which scalarises with a weight vector)."""

from __future__ import annotations

from typing import Any, Optional, Union

import gymnasium as gym
import numpy as np

from ._core import Spec

SpecLike = Union[Spec, str]

#: How far (in normalised units) a reward may lie outside ``[low, high]`` and still be clipped
#: into [0, 1] (float rounding); anything further is an error.
BOUND_TOLERANCE = 1e-6


class SpecReward(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Makes a multi-objective environment return the value of a spec on its reward vector.

    Each step, the reward vector ``r`` is min-max normalised to [0, 1] with the bounds of
    ``env.unwrapped.reward_space`` (or the given ``low`` / ``high``):
    ``(r - low) / (high - low)``, and the scalar reward is the spec's value on it. ``info`` gets
    ``"vector_reward"`` (the environment's vector), ``"normalized_reward"`` (the normalised one)
    and ``"spec"`` (the spec's canonical text).

    Args:
        env: a multi-objective environment (e.g. ``mo_gymnasium.make("four-room-v0")``).
        spec: a ``Spec`` or its text, over objectives ``o1`` … ``o{k}`` of the ``k`` reward
            components.
        low, high: the bounds of the reward components (a number or one per component); by
            default those of ``env.unwrapped.reward_space``. Every bound must be finite and
            ``high > low``.

    Raises:
        SpecError: the spec does not parse or names an objective beyond ``o{k}``.
        ValueError: a bound is infinite or ``high <= low``, or the environment has no
            ``reward_space`` and no bounds were given; at a step, a reward outside the bounds.

    The spec is ``self.reward_spec`` (never ``self.spec``: that is Gymnasium's ``EnvSpec``);
    ``set_spec`` changes it, e.g. between episodes.
    """

    def __init__(
        self,
        env: gym.Env,
        spec: SpecLike,
        low: Optional[Any] = None,
        high: Optional[Any] = None,
    ):
        gym.utils.RecordConstructorArgs.__init__(self, spec=str(spec), low=low, high=high)
        gym.Wrapper.__init__(self, env)
        space = getattr(env.unwrapped, "reward_space", None)
        if space is None and (low is None or high is None):
            raise ValueError(
                f"{env.unwrapped!r} has no reward_space: give the reward bounds as low= and high="
            )
        if space is not None:
            k = int(np.prod(space.shape))
        else:
            k = max(np.size(low), np.size(high))
        self.n_objectives = k
        self.reward_low = self._bound("low", space.low if low is None else low, k)
        self.reward_high = self._bound("high", space.high if high is None else high, k)
        flat = np.where(self.reward_high <= self.reward_low)[0]
        if flat.size:
            i = int(flat[0])
            raise ValueError(
                f"reward component {i + 1} (o{i + 1}) has high {self.reward_high[i]} <= low "
                f"{self.reward_low[i]}: min-max normalisation needs high > low"
            )
        self._range = self.reward_high - self.reward_low
        self.set_spec(spec)

    @staticmethod
    def _bound(name: str, value: Any, k: int) -> np.ndarray:
        b = np.asarray(value, dtype=np.float64).reshape(-1)
        if b.size not in (1, k):
            raise ValueError(f"{name} has {b.size} values; the rewards have {k} components")
        b = np.broadcast_to(b, (k,)).copy()
        bad = np.where(~np.isfinite(b))[0]
        if bad.size:
            i = int(bad[0])
            raise ValueError(
                f"reward component {i + 1} (o{i + 1}) has an infinite {name} bound ({b[i]}): a "
                f"spec needs rewards normalised to [0, 1]; give finite bounds with low= and high="
            )
        return b

    def set_spec(self, spec: SpecLike) -> None:
        """Replaces the spec (a ``Spec`` or its text; parsed for this environment's objective
        count, so ``o{k+1}`` and beyond raise ``SpecError``)."""
        self.reward_spec = Spec(spec.text if isinstance(spec, Spec) else spec, objectives=self.n_objectives)

    def normalise(self, reward: Any) -> np.ndarray:
        """The reward vector min-max normalised to [0, 1] (``float32``)."""
        r = np.asarray(reward, dtype=np.float64).reshape(-1)
        if r.shape != (self.n_objectives,):
            raise ValueError(
                f"the environment returned a reward of shape {np.shape(reward)}; expected "
                f"{self.n_objectives} components"
            )
        z = (r - self.reward_low) / self._range
        out = np.where((z < -BOUND_TOLERANCE) | (z > 1 + BOUND_TOLERANCE) | ~np.isfinite(z))[0]
        if out.size:
            i = int(out[0])
            raise ValueError(
                f"reward component {i + 1} (o{i + 1}) is {r[i]}, outside its bounds "
                f"[{self.reward_low[i]}, {self.reward_high[i]}]"
            )
        return np.clip(z, 0.0, 1.0).astype(np.float32)

    def step(self, action):
        """Steps the environment; returns ``(obs, spec_value, terminated, truncated, info)``."""
        observation, reward, terminated, truncated, info = self.env.step(action)
        normalised = self.normalise(reward)
        info["vector_reward"] = reward
        info["normalized_reward"] = normalised
        info["spec"] = str(self.reward_spec)
        return observation, float(self.reward_spec.eval(normalised)), terminated, truncated, info
