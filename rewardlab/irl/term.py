"""A learned reward as a reward term, and its file format.

* Discrete observations: :meth:`IRLResult.term` gives a :class:`rewardlab.terms.TableReward`
  ``r[s_t]`` (or ``r[s_t, a_t]``).
* Feature-based observations: :class:`FeatureReward` applies the learned ``θ`` (``r = θ·φ``) or
  MLP to features computed from the observation, so the reward carries over to observations that
  are not state indices (and, with informative features, to unseen states).

Files: :func:`save_reward_term` writes a ``.npz`` of plain arrays (read back with
``allow_pickle=False``; no code is ever unpickled) holding the reward table, the weights or MLP
layers and the features; :func:`load_reward_term` returns the term (``rl.load_reward`` reads a
whole reward config instead). ``IRLResult.save_table`` writes a ``.npy`` table for the TOML
config's ``table_reward`` type.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rewardlab.errors import ConfigError, EnvInterfaceError, InvalidParameterError, TermShapeError
from rewardlab.files import load_array_file
from rewardlab.terms.base import Term
from rewardlab.terms.task import TableReward
from rewardlab.transition import Transition

if TYPE_CHECKING:
    from rewardlab.irl.result import IRLResult

__all__ = [
    "FORMAT",
    "FeatureReward",
    "load_reward_term",
    "mlp_forward",
    "mlp_layers",
    "save_reward_term",
]

FloatArray = NDArray[np.float64]
Layers = tuple[tuple[FloatArray, FloatArray], ...]

#: Value of the ``format`` entry of a saved reward file.
FORMAT = "rewardlab.irl.reward/1"


def mlp_forward(layers: Layers, phi: ArrayLike) -> FloatArray:
    """``h ← tanh(h W + b)`` through the hidden layers, then a linear output: ``(..., F) → (...)``.

    Example:
        >>> import numpy as np
        >>> layers = ((np.eye(2), np.zeros(2)), (np.ones((2, 1)), np.array([0.5])))
        >>> mlp_forward(layers, np.zeros((3, 2))).tolist()
        [0.5, 0.5, 0.5]
    """
    h = np.asarray(phi, dtype=np.float64)
    for w, b in layers[:-1]:
        h = np.tanh(h @ w + b)
    w, b = layers[-1]
    return np.asarray((h @ w + b)[..., 0])


def mlp_layers(mlp: Any, n_in: int | None, who: str) -> Layers:
    """``mlp`` as float64 ``((W, b), ...)`` layers mapping ``n_in`` inputs to 1 output, checked.

    ``n_in=None`` takes the first layer's input width. ``who`` names the network in the errors
    (e.g. ``"FeatureReward: mlp"``, ``"AIRLReward: g"``); a layer whose shapes do not chain is an
    :class:`~rewardlab.errors.InvalidParameterError` naming its index and both shapes.
    """
    try:
        layers = tuple(
            (np.asarray(w, dtype=np.float64), np.asarray(b, dtype=np.float64)) for w, b in mlp
        )
    except (TypeError, ValueError) as exc:
        raise InvalidParameterError(f"{who} must be ((W, b), ...), got {exc}.") from exc
    if not layers:
        raise InvalidParameterError(f"{who} has no layers.")
    width = n_in if n_in is not None else layers[0][0].shape[0]
    for i, (w, b) in enumerate(layers):
        if w.ndim != 2 or w.shape[0] != width or b.shape != (w.shape[1],):
            raise InvalidParameterError(
                f"{who} layer {i} has W {w.shape} and b {b.shape}; expected W "
                f"({width}, k) and b (k,)."
            )
        width = w.shape[1]
    if width != 1:
        raise InvalidParameterError(f"{who}: the last layer must have 1 output, not {width}.")
    return layers


class FeatureReward(Term):
    """``r_t = θ·φ(s_t)`` (or an MLP of ``φ``): a learned reward over features.

    Args:
        features: a function of the batched observation returning ``(N, F)`` (with
            ``uses_action=True``: of ``(obs, action)``), or an ``(S, F)`` / ``(S, A, F)`` table
            indexed by integer observations (and actions).
        weights: ``θ`` ``(F,)`` of a linear reward.
        mlp: ``((W, b), ...)`` of an MLP reward (tanh hidden layers, linear output); exactly one
            of ``weights`` and ``mlp``.
        uses_action: features of ``(s, a)`` rather than ``s``.
        entry_reward: also pay the reward of the next observation when the episode terminates
            there, ``r_t += 1[terminated]·f(φ(s_{t+1}))`` (averaged over actions for state–action
            features): IRL on an MDP with terminal states learns the reward for *entering* a
            terminal state (:func:`rewardlab.irl.objective.effective_reward`).

    Example:
        >>> import numpy as np
        >>> from rewardlab.transition import Transition
        >>> term = FeatureReward(lambda obs: np.asarray(obs, float), weights=[1.0, -2.0])
        >>> term(Transition.single(np.array([3.0, 1.0]), 0, np.zeros(2), 0.0, False,
        ...                        False)).tolist()
        [1.0]
    """

    bounded = None

    def __init__(
        self,
        features: Callable[..., Any] | ArrayLike,
        *,
        weights: ArrayLike | None = None,
        mlp: Any = None,
        uses_action: bool = False,
        entry_reward: bool = False,
    ) -> None:
        if (weights is None) == (mlp is None):
            raise InvalidParameterError(
                "FeatureReward: pass exactly one of weights=θ (linear) or mlp=((W, b), ...)."
            )
        self.table: FloatArray | None = None
        self.features: Callable[..., Any] | None = None
        n_features: int | None = None
        if callable(features):
            self.features = features
        else:
            table = np.asarray(features, dtype=np.float64)
            if table.ndim != (3 if uses_action else 2) or not np.all(np.isfinite(table)):
                want = "(S, A, F)" if uses_action else "(S, F)"
                raise InvalidParameterError(
                    f"FeatureReward: a feature table must be a finite {want} array, got shape "
                    f"{table.shape}."
                )
            self.table = table
            n_features = table.shape[-1]
        self.uses_action = bool(uses_action)
        self.entry_reward = bool(entry_reward)
        if self.entry_reward and self.uses_action and self.table is None:
            raise InvalidParameterError(
                "FeatureReward: entry_reward with state-action features needs a feature table "
                "(S, A, F), to average the entry reward over actions."
            )
        self.weights: FloatArray | None = None
        self.mlp: Layers | None = None
        if weights is not None:
            w = np.asarray(weights, dtype=np.float64)
            if w.ndim != 1 or (n_features is not None and w.shape[0] != n_features):
                raise InvalidParameterError(
                    f"FeatureReward: weights must have shape (F,) with F = {n_features or 'F'} "
                    f"feature columns, got {w.shape}."
                )
            self.weights = w
        else:
            self.mlp = mlp_layers(mlp, n_features, "FeatureReward: mlp")

    @property
    def n_features(self) -> int:
        """``F``."""
        if self.weights is not None:
            return int(self.weights.shape[0])
        assert self.mlp is not None
        return int(self.mlp[0][0].shape[0])

    def _index(self, x: Any, n: int, size: int, what: str) -> NDArray[np.int64]:
        arr = np.asarray(x)
        if arr.shape != (n,) or not np.issubdtype(arr.dtype, np.integer):
            raise EnvInterfaceError(
                f"FeatureReward: with a feature table, {what} must be integer indices of shape "
                f"({n},), got dtype {arr.dtype} and shape {arr.shape}. Pass features=fn(obs) for "
                "other observations."
            )
        bad = (arr < 0) | (arr >= size)
        if bad.any():
            i = int(np.argmax(bad))
            raise EnvInterfaceError(
                f"FeatureReward: {what} of env {i} is {int(arr[i])}, outside the feature table's "
                f"{size} entries."
            )
        return arr.astype(np.int64)

    def phi(self, tr: Transition) -> FloatArray:
        """The ``(N, F)`` features of the transitions' observations (and actions)."""
        n = tr.num_envs
        if self.table is not None:
            s = self._index(tr.obs, n, self.table.shape[0], "observations")
            if self.uses_action:
                a = self._index(tr.action, n, self.table.shape[1], "actions")
                return np.asarray(self.table[s, a])
            return np.asarray(self.table[s])
        assert self.features is not None
        raw = self.features(tr.obs, tr.action) if self.uses_action else self.features(tr.obs)
        phi = np.asarray(raw, dtype=np.float64)
        if phi.shape != (n, self.n_features):
            raise TermShapeError(
                f"FeatureReward: features returned shape {phi.shape}; expected (N, F) = "
                f"({n}, {self.n_features}) for a batch of {n} envs."
            )
        return phi

    def _f(self, phi: FloatArray) -> FloatArray:
        if self.weights is not None:
            return np.asarray(phi @ self.weights)
        assert self.mlp is not None
        return mlp_forward(self.mlp, phi)

    def __call__(self, tr: Transition) -> np.ndarray:
        out = self._f(self.phi(tr))
        if self.entry_reward:
            done = np.asarray(tr.terminated, dtype=bool)
            if done.any():
                out = out + np.where(done, self._entry(tr), 0.0)
        return out

    def _entry(self, tr: Transition) -> FloatArray:
        """``f(φ(s_{t+1}))`` of every env (used where the episode terminated)."""
        n = tr.num_envs
        if self.table is not None:
            s2 = self._index(tr.next_obs, n, self.table.shape[0], "next observations")
            if self.uses_action:
                return np.asarray(self._f(self.table[s2]).mean(axis=-1))
            return self._f(self.table[s2])
        assert self.features is not None
        phi = np.asarray(self.features(tr.next_obs), dtype=np.float64)
        if phi.shape != (n, self.n_features):
            raise TermShapeError(
                f"FeatureReward: features returned shape {phi.shape} for the next observations; "
                f"expected ({n}, {self.n_features})."
            )
        return self._f(phi)

    def _params(self) -> dict[str, Any]:
        kind = "linear" if self.weights is not None else "mlp"
        return {
            "kind": kind,
            "n_features": self.n_features,
            "uses_action": self.uses_action,
            "entry_reward": self.entry_reward,
        }


def save_reward_term(path: str | Path, reward: IRLResult | FeatureReward) -> Path:
    """Write a learned reward (an :class:`IRLResult` or a :class:`FeatureReward`) to ``.npz``.

    Entries: ``format``, ``kind`` (``"linear"`` or ``"mlp"``), ``table`` (from a result: its
    :meth:`~rewardlab.irl.IRLResult.reward_table`), ``weights`` or ``mlp_W{i}``/``mlp_b{i}``,
    ``features`` (a feature table when known), ``uses_action``, ``entry_reward``, and
    ``gamma``/``horizon`` (−1: infinite) from a result.
    """
    from rewardlab.irl.result import IRLResult

    data: dict[str, Any] = {"format": np.str_(FORMAT)}
    if isinstance(reward, IRLResult):
        data["features"] = np.asarray(reward.features, dtype=np.float64)
        data["gamma"] = np.float64(reward.mdp.gamma)
        data["horizon"] = np.int64(-1 if reward.horizon is None else reward.horizon)
        data["uses_action"] = np.bool_(reward.per_action)
        data["entry_reward"] = np.bool_(reward.mdp.terminal.any())
        data["table"] = np.asarray(reward.reward_table(), dtype=np.float64)
        weights, mlp = reward.weights, reward.mlp
    elif isinstance(reward, FeatureReward):
        if reward.table is not None:
            data["features"] = reward.table
        data["uses_action"] = np.bool_(reward.uses_action)
        data["entry_reward"] = np.bool_(reward.entry_reward)
        weights, mlp = reward.weights, reward.mlp
    else:
        raise InvalidParameterError(
            "save_reward_term: expected an IRLResult or a FeatureReward, got "
            f"{type(reward).__name__}."
        )
    if weights is not None:
        data["kind"] = np.str_("linear")
        data["weights"] = np.asarray(weights, dtype=np.float64)
    else:
        assert mlp is not None
        data["kind"] = np.str_("mlp")
        for i, (w, b) in enumerate(mlp):
            data[f"mlp_W{i}"] = np.asarray(w, dtype=np.float64)
            data[f"mlp_b{i}"] = np.asarray(b, dtype=np.float64)
    p = Path(path)
    np.savez(p, **data)
    return p if p.suffix == ".npz" else p.with_name(p.name + ".npz")


def load_reward_term(
    path: str | Path,
    *,
    features: Callable[..., Any] | ArrayLike | None = None,
    index: Callable[[Any], Any] | None = None,
) -> Term:
    """Read a reward written by :func:`save_reward_term` (or a ``.npy`` table) as a reward term.

    Without ``features``: the stored reward table as a :class:`~rewardlab.terms.TableReward`
    (``index`` maps observations to state indices), or, when the file has no table, a
    :class:`FeatureReward` over the stored feature table. With ``features``: a
    :class:`FeatureReward` applying the stored weights or MLP to them.
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"load_reward_term: file {str(p)!r} does not exist.")
    loaded = load_array_file(p, "load_reward_term", kinds="biufU")
    table: FloatArray | None = None
    data: dict[str, NDArray[Any]] = {}
    if isinstance(loaded, np.ndarray):
        if loaded.dtype.kind not in "biuf":
            raise ConfigError(
                f"load_reward_term: {p} holds a {loaded.dtype} array; a reward table is numeric."
            )
        table = loaded
    else:
        data = loaded
    if table is not None:
        return TableReward(table, index=index)
    if str(data.get("format", "")) != FORMAT:
        raise ConfigError(
            f"load_reward_term: {p} is not a rewardlab reward file (format entry "
            f"{str(data.get('format'))!r}, expected {FORMAT!r}); write it with "
            "rewardlab.irl.save_reward_term or IRLResult.save."
        )
    uses_action = bool(data.get("uses_action", False))
    entry = bool(data.get("entry_reward", False))
    kind = str(data.get("kind", ""))
    weights: FloatArray | None = None
    mlp: Layers | None = None
    if kind == "linear":
        weights = data["weights"]
    elif kind == "mlp":
        n = sum(1 for k in data if k.startswith("mlp_W"))
        mlp = tuple((data[f"mlp_W{i}"], data[f"mlp_b{i}"]) for i in range(n))
    else:
        raise ConfigError(f"load_reward_term: {p} has kind {kind!r}; expected 'linear' or 'mlp'.")
    if features is None:
        if "table" in data:
            return TableReward(data["table"], index=index)
        if "features" not in data:
            raise ConfigError(
                f"load_reward_term: {p} stores no reward table and no feature table; pass "
                "features=fn(obs) -> (N, F)."
            )
        features = data["features"]
    return FeatureReward(
        features, weights=weights, mlp=mlp, uses_action=uses_action, entry_reward=entry
    )
