"""K independent actor-critic MLPs evaluated as one batched computation (torch, lazily imported).

Every parameter is stored stacked along a leading run axis of size ``K``: a layer is
``W ∈ R^{K×in×out}``, ``b ∈ R^{K×1×out}``, and a layer applied to ``x ∈ R^{K×B×in}`` is the batched
matmul ``h_k = x_k W_k + b_k`` (``torch.baddbmm``). Run ``k``'s outputs are a function of its own
slice only, so the gradient of run ``j``'s loss with respect to run ``k``'s parameters is exactly
zero for ``j ≠ k`` (the tests check this), and one batched matmul replaces ``K`` small ones.

The architecture is SB3's ``MlpPolicy`` for PPO: separate policy and value MLPs with hidden sizes
``net_arch`` and ``tanh`` (or ``relu``) activations; a linear policy head giving the logits of a
categorical distribution (``Discrete``) or the mean of a diagonal Gaussian with a
state-independent log standard deviation (``Box``); a linear value head. With ``ortho_init`` the
weights are orthogonal (Saxe et al., 2014) with gains ``√2`` (hidden), ``0.01`` (policy head) and
``1`` (value head) and the biases zero — Huang et al. (2022), "The 37 implementation details of
PPO", details 2 and 3. Each run is initialized from its own ``torch.Generator``.

Distributions (``a`` an action, ``μ``, ``σ = exp(log σ)`` per dimension, ``l`` the logits):

* categorical: ``log π(a) = l_a − log Σ_b exp l_b``, entropy ``−Σ_b π_b log π_b``;
* diagonal Gaussian: ``log π(a) = Σ_d [−(a_d − μ_d)²/(2σ_d²) − log σ_d − ½ log 2π]``,
  entropy ``Σ_d [½ + ½ log 2π + log σ_d]``.

Example:
    >>> import torch
    >>> net = ActorCritic.create(obs_dim=4, n_actions=2, continuous=False, net_arch=(8,),
    ...                          activation="tanh", ortho_init=True, log_std_init=0.0,
    ...                          seeds=[1, 2, 1], device="cpu")
    >>> out, value = net.forward(net.params, torch.zeros(3, 5, 4))
    >>> tuple(out.shape), tuple(value.shape), bool(torch.equal(value[0], value[2]))
    ((3, 5, 2), (3, 5), True)
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

__all__ = ["LOG_2PI", "ActorCritic", "entropy", "log_prob"]

#: ``log 2π``.
LOG_2PI = math.log(2.0 * math.pi)


def _torch() -> Any:
    from rewardlab.errors import require_extra

    return require_extra("torch", "torch", "trainer 'ppo'")


@dataclass
class ActorCritic:
    """The stacked parameters of ``K`` actor-critics and their batched forward pass.

    Attributes:
        flat: every parameter of run ``k`` in row ``k`` of one ``(K, P)`` leaf tensor (one
            gradient, one Adam update, one norm per run for all parameters together).
        layout: ``(name, offset, shape)`` of each parameter inside a row.
        pi_layers / vf_layers: the number of linear layers of each MLP (the head included).
        continuous: Gaussian (Box) rather than categorical (Discrete) policy.
        activation: ``"tanh"`` or ``"relu"``.
    """

    flat: Any
    layout: list[tuple[str, int, tuple[int, ...]]]
    pi_layers: int
    vf_layers: int
    continuous: bool
    activation: str
    _views: dict[str, Any] | None = field(default=None, repr=False)

    @classmethod
    def create(
        cls,
        *,
        obs_dim: int,
        n_actions: int,
        continuous: bool,
        net_arch: tuple[int, ...],
        activation: str,
        ortho_init: bool,
        log_std_init: float,
        seeds: list[int],
        device: str,
    ) -> ActorCritic:
        """Initialize run ``k`` from ``torch.Generator().manual_seed(seeds[k])``."""
        torch = _torch()
        sizes = [obs_dim, *net_arch]
        names: list[tuple[str, int, int, float]] = []
        for net, head, head_gain in (("pi", n_actions, 0.01), ("vf", 1, 1.0)):
            for i, (a, b) in enumerate(itertools.pairwise(sizes)):
                names.append((f"{net}{i}", a, b, math.sqrt(2.0)))
            names.append((f"{net}{len(sizes) - 1}", sizes[-1], head, head_gain))
        per_run: dict[str, list[Any]] = {}
        for seed in seeds:
            gen = torch.Generator().manual_seed(int(seed) % (2**63))
            for name, fan_in, fan_out, gain in names:
                w = torch.empty(fan_out, fan_in)  # nn.Linear's layout, as SB3 initializes it
                if ortho_init:
                    torch.nn.init.orthogonal_(w, gain=gain, generator=gen)
                    b = torch.zeros(1, fan_out)
                else:  # nn.Linear's default: U(±1/√fan_in)
                    bound = 1.0 / math.sqrt(fan_in)
                    w.uniform_(-bound, bound, generator=gen)
                    b = torch.empty(1, fan_out).uniform_(-bound, bound, generator=gen)
                per_run.setdefault(f"{name}.w", []).append(w.T.contiguous())
                per_run.setdefault(f"{name}.b", []).append(b)
            if continuous:
                per_run.setdefault("log_std", []).append(torch.full((1, n_actions), log_std_init))
        layout, rows, offset = [], [], 0
        for name, tensors in per_run.items():
            shape = tuple(tensors[0].shape)
            layout.append((name, offset, shape))
            offset += math.prod(shape)
            rows.append(torch.stack(tensors).reshape(len(seeds), -1))
        flat = torch.cat(rows, dim=1).to(device=device, dtype=torch.float32)
        flat = flat.requires_grad_(True)
        return cls(flat, layout, len(sizes), len(sizes), continuous, activation)

    @property
    def k(self) -> int:
        """Number of runs."""
        return int(self.flat.shape[0])

    def views(self, flat: Any) -> dict[str, Any]:
        """``{name: (K, *shape) view}`` of a ``(K, P)`` parameter tensor."""
        k = flat.shape[0]
        return {
            name: flat[:, off : off + math.prod(shape)].view(k, *shape)
            for name, off, shape in self.layout
        }

    @property
    def params(self) -> dict[str, Any]:
        """Views of :attr:`flat` by parameter name (made once, with autograd on, and reused:
        in-place updates of :attr:`flat` show through them)."""
        if self._views is None:
            import torch

            with torch.enable_grad():
                self._views = self.views(self.flat)
        return self._views

    def _mlp(self, params: dict[str, Any], net: str, layers: int, x: Any) -> Any:
        torch = _torch()
        act = torch.tanh if self.activation == "tanh" else torch.relu
        for i in range(layers):
            x = torch.baddbmm(params[f"{net}{i}.b"], x, params[f"{net}{i}.w"])
            if i < layers - 1:
                x = act(x)
        return x

    def forward(self, params: dict[str, Any], obs: Any) -> tuple[Any, Any]:
        """``(logits or mean (K, B, A), value (K, B))`` for observations ``(K, B, obs_dim)``."""
        out = self._mlp(params, "pi", self.pi_layers, obs)
        value = self._mlp(params, "vf", self.vf_layers, obs).squeeze(-1)
        return out, value

    def value(self, params: dict[str, Any], obs: Any) -> Any:
        """``V(obs)``, shape ``(K, B)``."""
        return self._mlp(params, "vf", self.vf_layers, obs).squeeze(-1)

    def log_std(self, params: dict[str, Any]) -> Any:
        """``log σ`` of the Gaussian policy, shape ``(K, 1, A)``."""
        return params["log_std"]


def log_prob(net: ActorCritic, params: dict[str, Any], out: Any, actions: Any) -> Any:
    """``log π(a | s)`` per sample, shape ``(K, B)`` (formulas in the module docstring).

    ``actions``: ``(K, B)`` integer indices (categorical) or ``(K, B, A)`` floats (Gaussian,
    unclipped, as sampled).
    """
    torch = _torch()
    if net.continuous:
        log_std = net.log_std(params)
        z = (actions - out) * torch.exp(-log_std)
        return (-0.5 * z * z - log_std - 0.5 * LOG_2PI).sum(-1)
    logp = torch.log_softmax(out, dim=-1)
    return logp.gather(-1, actions.long().unsqueeze(-1)).squeeze(-1)


def entropy(net: ActorCritic, params: dict[str, Any], out: Any) -> Any:
    """The policy's entropy per sample, shape ``(K, B)``."""
    torch = _torch()
    if net.continuous:
        log_std = net.log_std(params)
        return (0.5 + 0.5 * LOG_2PI + log_std).sum(-1).expand(out.shape[:-1])
    logp = torch.log_softmax(out, dim=-1)
    return -(torch.exp(logp) * logp).sum(-1)
