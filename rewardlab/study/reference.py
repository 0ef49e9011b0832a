"""A study's ``[reference]``: what each variant's learner is compared with (``rl.bottleneck``).

The optional table names one reference and how to compare::

    [reference]
    variant = "true_reward"       # the runs of this study's variant trained on the true reward
    # policy = "experts:scripted"   # or a scripted / pretrained policy, obs -> action
    # demonstrations = "expert.npz" # or an expert's trajectories (tabular envs)
    paired = true                 # default: true for variant and policy (same seeds), false for
                                  # demonstrations (episodes, not seeds)
    min_effect = [0.1, 0.05]      # optional (proxy, true), or one number; default 10 % of scale
    rel_min_effect = 0.1          # the fraction used when min_effect is not given

The reference is scored **under each variant's own reward** (its proxy) and under the study's
true metric, on the study's evaluation episodes:

* ``variant``: each seed's final greedy policy (the ``tabular_q`` trainer keeps it as
  ``extra["greedy_policy"]``) is rolled out through the learner variant's reward with
  :func:`~rewardlab.study.trainers.evaluate.evaluate_policy` — ``episodes`` episodes per seed,
  reset seeds :func:`~rewardlab.study.trainers.evaluate.episode_seed` ``(seed, i)``. When the
  true metric is ``env_reward`` the values are instead computed exactly from the tabular model
  (the expected return over an episode of the env's time limit, which the episodes estimate,
  without their noise; 16 seeds × 3 variants of the demo: well under a second instead of 30 s);
* ``policy``: ``module:attr`` is a callable ``obs -> action`` (wrap a pretrained model's
  ``predict`` in one), rolled out the same way for every study seed;
* ``demonstrations``: a ``.npz`` of integer ``states`` and ``actions``
  (:class:`rewardlab.irl.Demonstrations`, states with the final one) on a tabular env; each
  trajectory's transitions are scored with the variant's reward table and the env's reward (the
  true metric reads the episode record: ``env_reward``, a success ``threshold`` or ``fn``).

The values are stored in the study's store (meta ``"reference"``) when the study finishes, so
``rewardlab report DIR`` rebuilds the section without the study's code; :func:`bottleneck_summary`
turns them and each variant's final evaluations into one :func:`rewardlab.bottleneck` verdict per
variant (the reference variant itself is skipped).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rewardlab.errors import ConfigError, RewardlabError

__all__ = [
    "REFERENCE_KEYS",
    "ReferenceSpec",
    "bottleneck_summary",
    "check_reference",
    "evaluate_reference",
    "reference_from_dict",
]

REFERENCE_KEYS = ("variant", "policy", "demonstrations", "paired", "min_effect", "rel_min_effect")
_KINDS = ("variant", "policy", "demonstrations")


@dataclass(frozen=True)
class ReferenceSpec:
    """The parsed ``[reference]`` table (see the module docstring)."""

    kind: str
    target: str
    paired: bool
    min_effect: float | tuple[float, float] | None = None
    rel_min_effect: float = 0.1
    base_dir: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain data, as written in the study file."""
        out: dict[str, Any] = {self.kind: self.target, "paired": self.paired}
        if self.min_effect is not None:
            m = self.min_effect
            out["min_effect"] = list(m) if isinstance(m, tuple) else m
        out["rel_min_effect"] = self.rel_min_effect
        return out


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: expected a number >= 0, got {value!r}.")
    v = float(value)
    if not (math.isfinite(v) and v >= 0):
        raise ConfigError(f"{where}: expected a finite number >= 0, got {value!r}.")
    return v


def reference_from_dict(
    value: Any, source: str, variants: Sequence[str], base_dir: str | None = None
) -> ReferenceSpec | None:
    """Parse and check the ``[reference]`` table; errors name the file and the key path.

    Example:
        >>> reference_from_dict({"variant": "true_reward"}, "s.toml", ["proxy", "true_reward"])
        ReferenceSpec(kind='variant', target='true_reward', paired=True, min_effect=None, rel_min_effect=0.1, base_dir=None)
        >>> reference_from_dict({"variant": "truth"}, "s.toml", ["proxy"])
        Traceback (most recent call last):
        ...
        rewardlab.errors.ConfigError: s.toml: reference.variant: 'truth' is not a variant of this study; the variants are ['proxy'].
    """  # noqa: E501
    if value is None:
        return None
    if isinstance(value, ReferenceSpec):
        return value
    if not isinstance(value, Mapping):
        raise ConfigError(
            f"{source}: reference: expected a table with one of {list(_KINDS)}, got {value!r}."
        )
    unknown = sorted(set(value) - set(REFERENCE_KEYS))
    if unknown:
        raise ConfigError(
            f"{source}: reference: unknown key(s) {unknown}; allowed: {list(REFERENCE_KEYS)}."
        )
    kinds = [k for k in _KINDS if k in value]
    if len(kinds) != 1:
        raise ConfigError(
            f"{source}: reference: give exactly one of {list(_KINDS)} (the behaviour to compare "
            f"with), got {kinds or 'none'}."
        )
    kind = kinds[0]
    target = value[kind]
    where = f"{source}: reference.{kind}"
    if not isinstance(target, str) or not target:
        raise ConfigError(f"{where}: expected a non-empty string, got {target!r}.")
    if kind == "variant" and target not in variants:
        raise ConfigError(
            f"{where}: {target!r} is not a variant of this study; the variants are "
            f"{list(variants)}."
        )
    if kind == "variant" and len(variants) < 2:
        raise ConfigError(
            f"{where}: the study has only the variant {target!r}; add the variant(s) to compare "
            "with it."
        )
    if kind == "policy" and ":" not in target:
        raise ConfigError(
            f"{where}: expected 'package.module:attr' naming a callable obs -> action, got "
            f"{target!r}."
        )
    paired = value.get("paired", kind != "demonstrations")
    if not isinstance(paired, bool):
        raise ConfigError(f"{source}: reference.paired: expected true or false, got {paired!r}.")
    if paired and kind == "demonstrations":
        raise ConfigError(
            f"{source}: reference.paired: demonstrations are episodes, not the study's seeds; "
            "they cannot be paired. Remove paired or set it to false."
        )
    m = value.get("min_effect")
    min_effect: float | tuple[float, float] | None = None
    if isinstance(m, (list, tuple)):
        if len(m) != 2:
            raise ConfigError(
                f"{source}: reference.min_effect: expected one number or [proxy, true], got {m!r}."
            )
        min_effect = (
            _number(m[0], f"{source}: reference.min_effect[0]"),
            _number(m[1], f"{source}: reference.min_effect[1]"),
        )
    elif m is not None:
        min_effect = _number(m, f"{source}: reference.min_effect")
    rel = _number(value.get("rel_min_effect", 0.1), f"{source}: reference.rel_min_effect")
    return ReferenceSpec(kind, target, paired, min_effect, rel, base_dir)


# ---------------------------------------------------------------------------------------------
# Preflight and evaluation
# ---------------------------------------------------------------------------------------------


def _policy(ref: ReferenceSpec, where: str) -> Any:
    from rewardlab.config import resolve_ref

    fn = resolve_ref(ref.target, f"{where}: ", ref.base_dir)
    if not callable(fn):
        raise ConfigError(
            f"{where}: {ref.target!r} is a {type(fn).__name__}, not a callable obs -> action."
        )
    return fn


def _demos(ref: ReferenceSpec, study: Any, where: str) -> tuple[Any, Any]:
    from rewardlab.irl import Demonstrations

    path = Path(ref.target)
    if not path.is_absolute() and ref.base_dir is not None:
        path = Path(ref.base_dir) / path
    try:
        demos = Demonstrations.load(path)
        mdp = study.env.tabular(gamma=study.gamma)
    except RewardlabError as exc:
        raise ConfigError(f"{where}: {exc}") from exc
    for i, s in enumerate(demos.states):
        if s.size != demos.actions[i].size + 1:
            raise ConfigError(
                f"{where}: trajectory {i} has no final state ({s.size} states for "
                f"{demos.actions[i].size} actions); scoring a transition needs s_(t+1)."
            )
        if int(s.max()) >= mdp.n_states or int(demos.actions[i].max()) >= mdp.n_actions:
            raise ConfigError(
                f"{where}: trajectory {i} names a state or action outside the env's "
                f"{mdp.n_states} states and {mdp.n_actions} actions."
            )
    return demos, mdp


def check_reference(study: Any) -> None:
    """Refuse, before any work, a reference that cannot be evaluated (a :class:`ConfigError`)."""
    ref = getattr(study, "reference", None)
    if ref is None:
        return
    where = f"{study.source}: reference.{ref.kind}"
    if ref.kind == "variant" and study.trainer != "tabular_q":
        raise ConfigError(
            f"{where}: a variant as reference needs each run's final policy, which the "
            f"'tabular_q' trainer keeps; trainer {study.trainer!r} does not. Save the policy "
            "and name it with reference.policy = 'module:attr' instead."
        )
    if ref.kind == "policy":
        _policy(ref, where)
    if ref.kind == "demonstrations":
        _demos(ref, study, where)
        if study.true_metric.info_key is not None:
            raise ConfigError(
                f"{where}: demonstrations carry no info, so the true metric cannot read "
                f"info[{study.true_metric.info_key!r}]; use kind 'env_reward', a success "
                "threshold or fn."
            )


def _greedy(table: Any) -> Any:
    pi = np.asarray(table, dtype=np.int64)
    return lambda obs: int(pi[int(obs)])


def _raw_table(mdp: Any, variant: Any) -> Any:
    """The variant's raw reward ``Σ w_i·term_i`` (before any clip: what ``proxy_return`` sums)
    on every transition of ``mdp``, aligned with ``mdp.transitions.data``."""
    from rewardlab.study.trainers.tabular_model import TabularModel, tabulate_reward

    model = TabularModel.from_mdp(mdp, None, label="reference")
    return tabulate_reward(variant.build_reward(), model, None, f"variant {variant.name!r}").raw


def _exact_values(study: Any, variant: Any, policies: Mapping[int, Any]) -> dict[str, Any] | None:
    """Exact expected returns of greedy tables on a tabular env with the ``env_reward`` metric.

    ``J = μ·V_H`` with ``H`` the env's time limit (:func:`rewardlab.bottleneck.policy_values`):
    the expectation the evaluation episodes estimate, without their sampling noise. None when
    it does not apply (another true metric, no tabular model, a reward that cannot be tabulated).
    """
    import scipy.sparse as sp

    from rewardlab.bottleneck import policy_values
    from rewardlab.study.trainers.tabular_model import env_time_limit

    if study.true_metric.kind != "env_reward" or not all(
        isinstance(t, np.ndarray) for t in policies.values()
    ):
        return None
    try:
        mdp = study.env.tabular(gamma=study.gamma)
        env = study.env.make()
        try:
            horizon = env_time_limit(env)
        finally:
            env.close()
        raw = _raw_table(mdp, variant)
    except RewardlabError:
        return None
    if horizon is None:
        return None
    p = mdp.transitions
    proxy_mdp = mdp.with_reward(sp.csr_matrix((raw, p.indices, p.indptr), p.shape))
    seeds = sorted(policies)
    table = np.stack([policies[s] for s in seeds])
    return {
        "proxy": policy_values(proxy_mdp, table, horizon=horizon).tolist(),
        "true": policy_values(mdp, table, horizon=horizon).tolist(),
        "seeds": seeds,
        "exact": True,
    }


def _demo_values(study: Any, variant: Any, demos: Any, mdp: Any) -> dict[str, list[float]]:
    from rewardlab.study.types import EpisodeRecord

    proxy_table = _raw_table(mdp, variant)
    env_table = np.asarray(mdp.transition_reward, dtype=np.float64)
    p = mdp.transitions
    out: dict[str, list[float]] = {"proxy": [], "true": []}
    for i, (states, actions) in enumerate(zip(demos.states, demos.actions, strict=True)):
        proxy = env = 0.0
        for t, a in enumerate(actions):
            s, s2 = int(states[t]), int(states[t + 1])
            row = s * mdp.n_actions + int(a)
            lo, hi = int(p.indptr[row]), int(p.indptr[row + 1])
            hit = np.flatnonzero(p.indices[lo:hi] == s2)
            if hit.size == 0:
                raise ConfigError(
                    f"{study.source}: reference.demonstrations: trajectory {i}, step {t}: the "
                    f"env cannot go from state {s} to {s2} with action {int(a)}."
                )
            proxy += float(proxy_table[lo + hit[0]])
            env += float(env_table[lo + hit[0]])
        terminated = bool(mdp.terminal[int(states[-1])])
        record = EpisodeRecord(
            env_return=env,
            proxy_return=proxy,
            length=int(actions.size),
            terminated=terminated,
            truncated=not terminated,
            last_info={},
        )
        out["proxy"].append(proxy)
        out["true"].append(float(study.true_metric(record)))
    return out


def evaluate_reference(study: Any, runs: Sequence[Any]) -> dict[str, Any] | None:
    """The reference's proxy return (under each variant's reward) and true metric.

    Returns ``{"reference": spec, "variants": {name: {"proxy": [...], "true": [...],
    "seeds": [...] or None}}}`` (per seed: the mean over the evaluation episodes; per
    trajectory for demonstrations), or ``{"error": message}`` for a variant that could not be
    scored; None without a reference.
    """
    from rewardlab.study.trainers.evaluate import evaluate_policy

    ref = getattr(study, "reference", None)
    if ref is None:
        return None
    out: dict[str, Any] = {"reference": ref.to_dict(), "variants": {}}
    policies: dict[int, Any] = {}
    tables: dict[int, Any] = {}
    if ref.kind == "variant":
        for r in runs:
            if r.variant == ref.target and r.status == "finished":
                pi = r.extra.get("greedy_policy")
                if pi is not None:
                    policies[int(r.seed)] = _greedy(pi)
                    tables[int(r.seed)] = np.asarray(pi, dtype=np.int64)
    elif ref.kind == "policy":
        fn = _policy(ref, f"{study.source}: reference.policy")
        policies = {int(s): fn for s in study.seeds}
    demos = mdp = None
    if ref.kind == "demonstrations":
        demos, mdp = _demos(ref, study, f"{study.source}: reference.demonstrations")
    for v in study.variants:
        if ref.kind == "variant" and v.name == ref.target:
            continue
        try:
            if demos is not None:
                entry: dict[str, Any] = {**_demo_values(study, v, demos, mdp), "seeds": None}
            elif not policies:
                entry = {"error": f"no finished run of the reference variant {ref.target!r}"}
            elif tables and (exact := _exact_values(study, v, tables)) is not None:
                entry = exact
            else:
                proxy, true, seeds = [], [], []
                for seed, fn in sorted(policies.items()):
                    point = evaluate_policy(
                        study.env,
                        v,
                        fn,
                        study.schedule.episodes,
                        seed,
                        study.true_metric,
                        study.budget,
                        study.gamma,
                    )
                    proxy.append(point.proxy_return)
                    true.append(point.true_metric)
                    seeds.append(seed)
                entry = {"proxy": proxy, "true": true, "seeds": seeds}
        except Exception as exc:  # a user's policy may raise anything: a note, not a lost study
            entry = {"error": f"the reference could not be scored: {type(exc).__name__}: {exc}"}
        out["variants"][v.name] = entry
    return out


# ---------------------------------------------------------------------------------------------
# The verdicts
# ---------------------------------------------------------------------------------------------


def bottleneck_summary(
    results: Mapping[str, Sequence[Any]],
    reference: Mapping[str, Any] | None,
    *,
    seed: int = 0,
    n_boot: int = 2000,
    confidence: float = 0.95,
) -> dict[str, Any] | None:
    """One ``rl.bottleneck`` verdict per variant: its finished runs against the reference.

    The learner's values are each finished run's final evaluation on the training env
    (``final["train"]``: mean proxy return and mean true metric over the evaluation episodes).
    Paired references are matched seed by seed (seeds missing on either side are dropped and
    counted in ``note``). Returns ``{variant: BottleneckResult.to_dict() | {"error": ...}}``
    plus ``"reference"`` (the spec), or None when the study has no reference.
    """
    from rewardlab.bottleneck import bottleneck

    if not reference:
        return None
    spec = dict(reference.get("reference", {}))
    out: dict[str, Any] = {"reference": spec, "variants": {}}
    paired = bool(spec.get("paired", False))
    m = spec.get("min_effect")
    min_effect = tuple(m) if isinstance(m, list) else m
    for name, ref in reference.get("variants", {}).items():
        if "error" in ref:
            out["variants"][name] = {"error": ref["error"]}
            continue
        learner = {
            int(r.seed): r.final["train"]
            for r in results.get(name, [])
            if r.status == "finished" and "train" in r.final
        }
        rp, rt = list(ref["proxy"]), list(ref["true"])
        note = ""
        if paired and ref.get("seeds") is not None:
            by_seed = dict(zip(ref["seeds"], zip(rp, rt, strict=True), strict=True))
            common = sorted(set(learner) & set(by_seed))
            dropped = len(set(learner) ^ set(by_seed))
            if dropped:
                note = f"{dropped} seed(s) without both a learner run and a reference dropped"
            lp = [learner[s].proxy_return for s in common]
            lt = [learner[s].true_metric for s in common]
            rp = [by_seed[s][0] for s in common]
            rt = [by_seed[s][1] for s in common]
        else:
            points = [learner[s] for s in sorted(learner)]
            lp = [p.proxy_return for p in points]
            lt = [p.true_metric for p in points]
        try:
            res = bottleneck(
                lp,
                lt,
                rp,
                rt,
                paired=paired,
                min_effect=min_effect,
                rel_min_effect=float(spec.get("rel_min_effect", 0.1)),
                rng=np.random.default_rng(seed),
                n_boot=n_boot,
                confidence=confidence,
            )
        except RewardlabError as exc:
            out["variants"][name] = {"error": f"no verdict: {exc}"}
            continue
        entry = res.to_dict()
        if note:
            entry["note"] = note
        out["variants"][name] = entry
    return out
