"""AIRL's two networks, the learned reward as a term, and their file format.

``g(s)`` (the reward) and ``h(s)`` (the shaping potential) are MLPs of the observation,
standardized with fixed statistics of the demonstrations (``x = (s − μ)/σ``, saved with the
weights)::

    MLP(x) = W_L·act(… act(W_1·x + b_1) …) + b_L        (act: tanh or relu; scalar output)

The discriminator's logit (Fu, Luo & Levine 2018, eq. 4–5) is built from them by
:func:`airl_logit`::

    f(s, a, s') = g(s) + γ·h(s')·[not terminated] − h(s)
    D(s, a, s') = exp f / (exp f + π(a|s)),   logit D = f − log π(a|s)

Training runs in torch (:mod:`rewardlab.irl.adversarial`); once trained, the networks are plain
numpy arrays (:class:`AIRLReward`), so using the reward in an env step needs no torch.

Files (:meth:`AIRLReward.save` / :func:`load_airl_reward`): ``NAME.pt``, a torch state dict
of tensors only (``torch.save``; read back with ``torch.load(weights_only=True)``, so no code is
unpickled) and ``NAME.json``, the architecture (``format``, ``obs_dim``, ``hidden``,
``activation``, ``gamma``, ``obs_mean``, ``obs_std``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rewardlab.errors import ConfigError, InvalidParameterError, require_extra
from rewardlab.irl.term import mlp_layers
from rewardlab.terms.base import Term
from rewardlab.transition import Transition

__all__ = [
    "AIRL_FORMAT",
    "AIRLReward",
    "LearnedStateReward",
    "airl_logit",
    "load_airl_reward",
    "shaped_f",
]

FloatArray = NDArray[np.float64]
Layers = list[tuple[FloatArray, FloatArray]]

#: ``format`` entry of an AIRL reward's JSON.
AIRL_FORMAT = "rewardlab.irl.airl/1"
ACTIVATIONS = ("tanh", "relu")


def shaped_f(g_s: Any, h_s: Any, h_next: Any, terminated: Any, gamma: float) -> Any:
    """``f = g(s) + γ·h(s')·[not terminated] − h(s)`` (numpy arrays or torch tensors).

    ``h(s')`` is replaced by 0 after a terminal step (the value of a terminal state is 0); after
    a truncated step it is ``h`` of the real final observation.

    Example:
        >>> shaped_f(np.array([1.0, 1.0]), np.array([2.0, 2.0]), np.array([3.0, 3.0]),
        ...          np.array([False, True]), 0.9).round(6).tolist()
        [1.7, -1.0]
    """
    if isinstance(h_next, np.ndarray):
        h_next = np.where(terminated, 0.0, h_next)
    else:  # torch
        h_next = h_next.masked_fill(terminated, 0.0)
    return g_s + gamma * h_next - h_s


def airl_logit(f: Any, log_pi: Any) -> Any:
    """The discriminator's logit ``log D − log(1 − D) = f − log π(a|s)``: the expert's
    probability is ``D = σ(f − log π)``; it is also the policy's training reward."""
    return f - log_pi


def _forward(layers: Layers, activation: str, x: FloatArray) -> FloatArray:
    h = x
    for w, b in layers[:-1]:
        h = h @ w + b
        h = np.tanh(h) if activation == "tanh" else np.maximum(h, 0.0)
    w, b = layers[-1]
    return np.asarray((h @ w + b)[..., 0])


class AIRLReward:
    """The learned ``g`` and ``h`` as numpy functions of batched observations.

    Args:
        g_layers / h_layers: ``[(W (in, out), b (out,)), ...]``, the last with one output.
        activation: ``"tanh"`` or ``"relu"``.
        gamma: the discount ``f`` was trained with (the shaping's).
        obs_mean / obs_std: the input standardization ``(s − μ)/σ``.
    """

    def __init__(
        self,
        g_layers: Layers,
        h_layers: Layers,
        activation: str,
        gamma: float,
        obs_mean: Any,
        obs_std: Any,
    ) -> None:
        if activation not in ACTIVATIONS:
            raise InvalidParameterError(
                f"AIRLReward: activation must be one of {ACTIVATIONS}, got {activation!r}."
            )
        self.activation = activation
        self.gamma = float(gamma)
        self.obs_mean = np.asarray(obs_mean, np.float64).reshape(-1)
        self.obs_std = np.asarray(obs_std, np.float64).reshape(-1)
        self.obs_dim = int(self.obs_mean.size)
        self.g_layers = list(mlp_layers(g_layers, self.obs_dim, "AIRLReward: g"))
        self.h_layers = list(mlp_layers(h_layers, self.obs_dim, "AIRLReward: h"))

    @property
    def hidden(self) -> tuple[int, ...]:
        """Hidden layer sizes (the same for g and h)."""
        return tuple(int(w.shape[1]) for w, _ in self.g_layers[:-1])

    def _x(self, obs: Any) -> FloatArray:
        x = np.asarray(obs, dtype=np.float64)
        x = x.reshape(x.shape[0], -1) if x.ndim > 1 else x.reshape(-1, 1)
        if x.shape[1] != self.obs_dim:
            raise InvalidParameterError(
                f"AIRL reward: observations have {x.shape[1]} values, the networks take "
                f"{self.obs_dim}."
            )
        return (x - self.obs_mean) / self.obs_std

    def g(self, obs: Any) -> FloatArray:
        """The learned reward ``g(s)``, ``(N,)``."""
        return _forward(self.g_layers, self.activation, self._x(obs))

    def h(self, obs: Any) -> FloatArray:
        """The learned potential ``h(s)``, ``(N,)``."""
        return _forward(self.h_layers, self.activation, self._x(obs))

    def f(self, obs: Any, next_obs: Any, terminated: Any) -> FloatArray:
        """``f(s, a, s') = g(s) + γ·h(s')·[not terminated] − h(s)``, ``(N,)``."""
        return np.asarray(
            shaped_f(
                self.g(obs), self.h(obs), self.h(next_obs), np.asarray(terminated, bool), self.gamma
            )
        )

    def term(self) -> LearnedStateReward:
        """``g`` as a reward term (of ``s_t``)."""
        return LearnedStateReward(self)

    def shaping(self) -> Any:
        """``h`` as a potential: ``rl.PotentialShaping(h, gamma)`` (``F = γh(s') − h(s)``,
        ``h(s') = 0`` at termination)."""
        from rewardlab.shaping.potential_shaping import PotentialShaping

        return PotentialShaping(self.h, self.gamma)

    def reward(self, shaping: bool = False) -> Any:
        """An ``rl.Reward``: ``{"airl_g": g}``, or with ``shaping`` also ``{"airl_shaping":
        γh(s') − h(s)}`` (their sum is AIRL's ``f``)."""
        from rewardlab.reward import Reward

        terms: dict[str, Any] = {"airl_g": self.term()}
        if shaping:
            terms["airl_shaping"] = self.shaping()
        return Reward(terms)

    # -- files -------------------------------------------------------------------------------
    def architecture(self) -> dict[str, Any]:
        """The JSON half of the file format."""
        return {
            "format": AIRL_FORMAT,
            "obs_dim": self.obs_dim,
            "hidden": list(self.hidden),
            "activation": self.activation,
            "gamma": self.gamma,
            "obs_mean": self.obs_mean.tolist(),
            "obs_std": self.obs_std.tolist(),
        }

    def state_dict(self) -> dict[str, Any]:
        """``{"g.0.weight": (out, in) tensor, "g.0.bias": ..., "h.…"}`` (torch's layout)."""
        torch: Any = require_extra("torch", "torch", "AIRLReward.save")
        out: dict[str, Any] = {}
        for name, layers in (("g", self.g_layers), ("h", self.h_layers)):
            for i, (w, b) in enumerate(layers):
                out[f"{name}.{i}.weight"] = torch.as_tensor(w.T.copy())
                out[f"{name}.{i}.bias"] = torch.as_tensor(b.copy())
        return out

    def save(self, path: str | Path) -> tuple[Path, Path]:
        """Write ``PATH.pt`` (state dict) and ``PATH.json`` (architecture); returns both."""
        torch: Any = require_extra("torch", "torch", "AIRLReward.save")
        p = Path(path)
        base = p.with_suffix("") if p.suffix in (".pt", ".json") else p
        pt, js = base.with_name(base.name + ".pt"), base.with_name(base.name + ".json")
        torch.save(self.state_dict(), pt)
        js.write_text(json.dumps(self.architecture(), indent=2) + "\n")
        return pt, js


def load_airl_reward(path: str | Path) -> AIRLReward:
    """Read :meth:`AIRLReward.save`'s pair (``PATH``, ``PATH.pt`` or ``PATH.json``); the state
    dict is loaded with ``torch.load(weights_only=True)``. Errors name the file and the key."""
    torch: Any = require_extra("torch", "torch", "load_airl_reward")
    p = Path(path)
    base = p.with_suffix("") if p.suffix in (".pt", ".json") else p
    pt, js = base.with_name(base.name + ".pt"), base.with_name(base.name + ".json")
    for f in (pt, js):
        if not f.is_file():
            raise ConfigError(
                f"AIRL reward: {f} does not exist (save writes NAME.pt and NAME.json)."
            )
    try:
        arch = json.loads(js.read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"AIRL reward: {js}: not valid JSON ({exc}).") from None
    if not isinstance(arch, dict) or arch.get("format") != AIRL_FORMAT:
        got = arch.get("format") if isinstance(arch, dict) else type(arch).__name__
        raise ConfigError(f"AIRL reward: {js}: key 'format' is {got!r}, expected {AIRL_FORMAT!r}.")
    for key in ("obs_dim", "hidden", "activation", "gamma", "obs_mean", "obs_std"):
        if key not in arch:
            raise ConfigError(f"AIRL reward: {js}: missing key {key!r}.")
    try:
        state = torch.load(pt, weights_only=True, map_location="cpu")
    except Exception as exc:
        raise ConfigError(
            f"AIRL reward: {pt}: not a state dict of tensors ({type(exc).__name__}: {exc})."
        ) from None
    n_layers = len(arch["hidden"]) + 1
    layers: dict[str, Layers] = {}
    for name in ("g", "h"):
        layers[name] = []
        for i in range(n_layers):
            wk, bk = f"{name}.{i}.weight", f"{name}.{i}.bias"
            if wk not in state or bk not in state:
                raise ConfigError(
                    f"AIRL reward: {pt}: missing key {wk!r} or {bk!r} for hidden={arch['hidden']}."
                )
            w = state[wk].detach().double().numpy().T.copy()
            b = state[bk].detach().double().numpy().copy()
            layers[name].append((w, b))
    std = np.asarray(arch["obs_std"], np.float64)
    if (
        std.size != int(arch["obs_dim"])
        or not np.all(std > 0)
        or not math.isfinite(float(arch["gamma"]))
    ):
        raise ConfigError(f"AIRL reward: {js}: 'obs_std' must be {arch['obs_dim']} values > 0.")
    try:
        return AIRLReward(
            layers["g"], layers["h"], arch["activation"], arch["gamma"], arch["obs_mean"], std
        )
    except InvalidParameterError as exc:
        raise ConfigError(f"AIRL reward: {pt} / {js}: {exc}") from None


class LearnedStateReward(Term):
    """AIRL's learned reward ``r(s_t, a_t, s_{t+1}) = g(s_t)`` as a term.

    Note:
        ``g`` is unbounded (an MLP's output) and ignores the action and ``s_{t+1}``; pair it with
        :meth:`AIRLReward.shaping` to get the discriminator's ``f`` back.
    """

    bounded = None

    def __init__(self, model: AIRLReward) -> None:
        self.model = model

    def __call__(self, tr: Transition) -> np.ndarray:
        return self.model.g(tr.obs)

    def _params(self) -> dict[str, Any]:
        return {"hidden": list(self.model.hidden), "obs_dim": self.model.obs_dim}
