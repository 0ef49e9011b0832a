"""The ``"tabular_q"`` trainer: vectorized tabular Q-learning on the env's own model ``P``.

All runs of a batch (seeds × reward variants) are trained at once by
:class:`~rewardlab.study.trainers.tabular_engine.QLearningBatch` (its docstring states the update
rule — Watkins & Dayan, 1992 — the ε schedule, truncation and the random streams), simulating
transitions from ``P`` exactly as the Gymnasium env steps (``terminated`` = the next state is
terminal; truncation at the env's ``TimeLimit``, bootstrapping from the real next state). Each
variant's reward is tabulated once per env by
:func:`~rewardlab.study.trainers.tabular_model.tabulate_reward`.

Hyperparameters (the study's ``[trainer]`` table; :class:`TabularQConfig`)::

    learning_rate = 0.1          # α
    epsilon_start = 1.0          # ε_0
    epsilon_end = 0.05           # ε after the decay
    epsilon_decay_steps = ...    # T_ε, default budget // 2 (linear decay)
    initial_q = 0.0              # Q_0(s, a)
    eval_epsilon = 0.05          # only when the schedule is not deterministic
    train_log_windows = 100      # training episodes are averaged in this many windows of steps
    engine = "auto"              # "numba" (extra `fast`), "numpy", or "auto"
    threads = 1                  # numba: threads over the runs (the study's workers already
                                 # use the cores; results are the same for any value)

Evaluation: at every schedule point, ``episodes`` Monte-Carlo episodes per run with the greedy
policy (ties → lowest action index; ``eval_epsilon``-greedy when the schedule is not
deterministic). Evaluation episode ``i`` of seed ``k`` uses the same random stream at every point,
for every variant and on every env (common random numbers, as
:func:`~rewardlab.study.trainers.evaluate.evaluate_policy` reuses reset seeds); ``final["train"]``
is the evaluation at ``step = budget``. The engine sees no ``info``: ``EpisodeRecord.last_info`` is
empty, so a ``"success"`` true metric needs ``threshold`` (env return ``>= threshold``) or a
predicate ``fn``; one that reads an ``info`` key is refused (use ``threshold``, ``"env_reward"`` or
trainer ``"sb3"``). Success is never inferred from termination.

:meth:`TabularQTrainer.preflight` checks, before any work, every hyperparameter (unknown keys get
the closest known name; types, ranges, NaN), that the env and every env variant have a tabular
model with the same numbers of states and actions and a time limit, that each variant's reward can
be tabulated (no normalizer), the true metric, and that a batch's Q-tables fit in
:data:`MAX_Q_BYTES`.

``train_episodes``: training is split into ``train_log_windows`` equal windows of steps; each
window in which episodes ended gives one record ``{"step": <steps at the window's end>,
"episodes": n, "proxy_return", "env_return", "length", "term_returns"}`` holding the **means** over
those ``n`` episodes (a subsample that keeps the store small: a run of 10⁵ steps can end 10⁴
episodes).
``wall_time`` is the batch's wall time divided by its number of runs; ``extra`` holds the engine,
the resolved hyperparameters, the time limit and the final greedy policy (``greedy_policy``, one
action per state) — nothing that depends on which other runs shared the batch.

Note:
    With ``Q_0 = 0``, learning with potential-based shaping is learning without it from
    ``Q_0(s, a) = Φ(s)`` (Wiewiora, 2003). A potential that is negative away from the goal, with
    ``Φ = 0`` at every terminal state, therefore starts the learner *pessimistic*: ending the
    episode anywhere (a hole) looks better than going on, and exploration suffers. On slippery
    FrozenLake 8×8 (16 seeds, 2·10⁵ steps, the defaults) the sparse reward reached the goal in
    53 % of greedy episodes, ``Φ = −distance`` in 0 %, and ``Φ = γ^distance`` (close to ``V*``)
    in 53 %, after 18 % at 2·10⁴ steps (sparse: 2 %). The optimal policy is the same for all three;
    the learning speed is not.

Refused, with an error naming the cause: a variant with a normalizer (return scaling is
non-stationary, so no fixed table represents it), non-Markovian terms, time-dependent potentials,
terms reading ``t``/``truncated``/``info``, env variants whose state or action counts differ.

Example:
    >>> from rewardlab.study import EnvSpec, EvalSchedule, RunTask, TrueMetric, VariantSpec
    >>> sparse = VariantSpec("sparse", {"terms": {"task": {"type": "env_reward"}}})
    >>> env = EnvSpec(id="FrozenLake-v1", kwargs={"map_name": "4x4", "is_slippery": False})
    >>> tasks = [RunTask(sparse, seed, env, {}, 3000, EvalSchedule(1000, 5),
    ...                  TrueMetric("env_reward"), 0.95, "tabular_q", {"engine": "numpy"})
    ...          for seed in (0, 1)]
    >>> [(r.status, r.final["train"].true_metric) for r in TabularQTrainer().train_batch(tasks)]
    [('finished', 1.0), ('finished', 1.0)]
"""

from __future__ import annotations

import math
import time
import traceback
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from rewardlab.checks import check_bounds
from rewardlab.errors import ConfigError, InvalidParameterError
from rewardlab.study.trainers.base import failed_result
from rewardlab.study.trainers.rng import stream_key
from rewardlab.study.trainers.tabular_engine import (
    ENGINES,
    EvalArrays,
    QLearningBatch,
    engine_info,
)
from rewardlab.study.trainers.tabular_model import (
    RewardTable,
    TabularModel,
    greedy_rollout,
    tabulate_reward,
)
from rewardlab.study.types import (
    LOOPS_ROLLOUT_KEY,
    TRAIN_ENV,
    EpisodeRecord,
    EvalPoint,
    RunResult,
)

__all__ = [
    "MAX_Q_BYTES",
    "TabularQConfig",
    "TabularQTrainer",
    "eval_points",
    "reward_table",
    "run_keys",
]

#: The Q-tables of one batch (runs x states x actions float64) may take at most this many bytes.
MAX_Q_BYTES = 4 * 2**30


@dataclass(frozen=True)
class TabularQConfig:
    """Hyperparameters of ``"tabular_q"`` (see the module docstring for their meaning).

    Example:
        >>> TabularQConfig.from_hyperparams({"learning_rate": 0.5}).decay_steps(1000)
        500
    """

    learning_rate: float = 0.1
    epsilon_start: float = 1.0
    epsilon_end: float = 0.05
    epsilon_decay_steps: int | None = None
    initial_q: float = 0.0
    eval_epsilon: float = 0.05
    train_log_windows: int = 100
    engine: str = "auto"
    threads: int = 1

    @classmethod
    def from_hyperparams(cls, hp: Mapping[str, Any]) -> TabularQConfig:
        """Validate a ``[trainer]`` table (errors name the key, the value and the fix)."""
        import difflib

        known = [f.name for f in fields(cls)]
        unknown = sorted(set(hp) - set(known))
        if unknown:
            hints = []
            for key in unknown:
                close = difflib.get_close_matches(str(key), known, n=1)
                if close:
                    hints.append(f"trainer.{key}: did you mean {close[0]!r}?")
            raise ConfigError(
                f"trainer 'tabular_q': unknown hyperparameter(s) {unknown}. "
                + (" ".join(hints) + " " if hints else "")
                + f"The known ones are {known}."
            )
        cfg = cls(**dict(hp))

        def bad(key: str, need: str) -> ConfigError:
            return ConfigError(
                f"trainer 'tabular_q': trainer.{key} must be {need}, got {getattr(cfg, key)!r}."
            )

        for key in (
            "learning_rate",
            "epsilon_start",
            "epsilon_end",
            "eval_epsilon",
            "initial_q",
        ):
            v = getattr(cfg, key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise bad(key, "a finite number")
        if not 0.0 < cfg.learning_rate <= 1.0:
            raise bad("learning_rate", "in (0, 1]")
        for key in ("epsilon_start", "epsilon_end", "eval_epsilon"):
            if not 0.0 <= getattr(cfg, key) <= 1.0:
                raise bad(key, "in [0, 1]")
        d = cfg.epsilon_decay_steps
        if d is not None and (isinstance(d, bool) or not isinstance(d, int) or d < 0):
            raise bad("epsilon_decay_steps", "a non-negative int (or absent: budget // 2)")
        for key in ("train_log_windows", "threads"):
            w = getattr(cfg, key)
            if isinstance(w, bool) or not isinstance(w, int) or w < 1:
                raise bad(key, "a positive int")
        if not isinstance(cfg.engine, str) or cfg.engine not in ENGINES:
            raise bad("engine", f"one of {ENGINES}")
        return cfg

    def decay_steps(self, budget: int) -> int:
        """``T_ε``: ``epsilon_decay_steps``, or half the budget."""
        return budget // 2 if self.epsilon_decay_steps is None else self.epsilon_decay_steps


def run_keys(variant: str, seeds: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """The training streams (per variant and seed) and evaluation streams (per seed) of runs."""
    train = [stream_key("rewardlab.tabular_q.train", variant, int(s)) for s in seeds]
    ev = [stream_key("rewardlab.tabular_q.eval", int(s)) for s in seeds]
    return np.array(train, dtype=np.uint64), np.array(ev, dtype=np.uint64)


def eval_points(
    ev: EvalArrays, step: int, metric: Any, names: list[tuple[str, ...]]
) -> list[EvalPoint]:
    """One :class:`EvalPoint` per run from the engine's episode arrays.

    ``"env_reward"`` and ``"success"`` by ``threshold`` are computed directly, with the same float
    operations as :meth:`EvalPoint.from_episodes` (Python sums in episode order), hence identical
    values; a custom metric or a success predicate is called on :class:`EpisodeRecord` objects
    (``last_info`` empty). A success metric that reads ``info`` (the engine has none) or has no
    signal raises :class:`~rewardlab.errors.ConfigError`.
    """
    if metric.kind == "success" and metric.fn is None and metric.threshold is None:
        raise ConfigError(
            f"trainer 'tabular_q': true metric {metric.describe()} cannot be computed: the tabular "
            "engine simulates from P and has no info, and success is never inferred from "
            "termination. Set [true_metric] threshold = X (env return >= X) or "
            'fn = "module:predicate", or use kind = "env_reward".'
        )
    out = []
    n = ev.proxy.shape[1]
    for r, term_names in enumerate(names):
        proxy, env = ev.proxy[r].tolist(), ev.env[r].tolist()
        length, term, trunc = ev.length[r].tolist(), ev.terminated[r].tolist(), ev.truncated[r]
        trunc_l = trunc.tolist()
        cols = {k: ev.terms[r, :, i].tolist() for i, k in enumerate(term_names)}
        if metric.kind == "custom" or metric.fn is not None:
            eps = [
                EpisodeRecord(
                    env_return=env[i],
                    proxy_return=proxy[i],
                    length=int(length[i]),
                    terminated=bool(term[i]),
                    truncated=bool(trunc_l[i]),
                    term_returns={k: c[i] for k, c in cols.items()},
                )
                for i in range(n)
            ]
            out.append(EvalPoint.from_episodes(step, eps, metric))
            continue
        if metric.kind == "env_reward":
            true = env
        else:
            true = [float(env[i] >= metric.threshold) for i in range(n)]
        out.append(
            EvalPoint(
                step=int(step),
                true_metric=sum(true) / n,
                proxy_return=sum(proxy) / n,
                env_return=sum(env) / n,
                episode_length=sum(length) / n,
                episodes=n,
                term_returns={k: sum(c) / n for k, c in cols.items()},
            )
        )
    return out


def reward_table(mdp: Any, variant: Any) -> np.ndarray:
    """A variant's reward on every transition of ``mdp``, aligned with ``mdp.transitions.data``.

    This is the reward tabular Q-learning learns from — ``Σ w_i·term_i`` clipped by the variant's
    clip — e.g. for :func:`rewardlab.verify.invariance`. Variants the trainer refuses (a
    normalizer, terms that cannot be tabulated) raise the same errors.

    Example:
        >>> import rewardlab as rl
        >>> from rewardlab.study import VariantSpec
        >>> mdp = rl.mdp.gridworld(["S.G"], gamma=0.9)
        >>> v = VariantSpec("v", rl.Reward({"task": rl.terms.EnvReward()}), clip=(0.0, 0.5))
        >>> reward_table(mdp, v).tolist() == [0.0 if r == 0 else 0.5 for r in
        ...                                   mdp.transition_reward.tolist()]
        True
    """
    model = TabularModel.from_mdp(mdp, None, label=str(mdp.meta.get("env_id") or "the MDP"))
    return TabularQTrainer._variant_tables(variant, {TRAIN_ENV: model})[TRAIN_ENV].total


def _group_key(task: Any) -> str:
    return repr(
        (
            task.env.to_dict(),
            {k: v.to_dict() for k, v in sorted(task.env_variants.items())},
            task.budget,
            task.schedule,
            task.true_metric,
            task.gamma,
            sorted(task.hyperparams.items()),
        )
    )


def _check_info_key(spec: Any, metric: Any) -> None:
    if metric.kind != "success" or metric.info_key is None:
        return
    raise ConfigError(
        f"trainer 'tabular_q': true metric 'success' reads info[{metric.info_key!r}] of "
        f"{spec.label}, but the tabular engine simulates from P and sees no info. Set "
        '[true_metric] threshold = X (env return >= X) or fn = "module:predicate", use '
        'kind = "env_reward", or trainer "sb3".'
    )


class TabularQTrainer:
    """Vectorized tabular Q-learning (``"tabular_q"``, batched); see the module docstring."""

    name = "tabular_q"
    batched = True

    def preflight(self, tasks: list[Any]) -> None:
        """Check ``tasks`` before any work; raises :class:`ConfigError` (see the module doc).

        Checks every group of tasks that would be trained together: the hyperparameters
        (:meth:`TabularQConfig.from_hyperparams`), the tabular models of the env and every env
        variant (same numbers of states and actions, a time limit), the true metric, each
        variant's reward table, and the batch's Q-table memory against :data:`MAX_Q_BYTES`.
        """
        from rewardlab.errors import RewardlabError

        groups: dict[str, list[Any]] = {}
        for t in tasks:
            groups.setdefault(_group_key(t), []).append(t)
        for group in groups.values():
            common = group[0]
            TabularQConfig.from_hyperparams(common.hyperparams)
            try:
                envs = self._models(common)
            except RewardlabError as exc:
                raise ConfigError(f"trainer 'tabular_q': {exc}") from exc
            _check_info_key(common.env, common.true_metric)
            if common.true_metric.kind == "success" and not common.true_metric.resolved:
                raise ConfigError(
                    f"trainer 'tabular_q': true metric {common.true_metric.describe()}; set "
                    '[true_metric] threshold = X or fn = "module:predicate", or use '
                    'kind = "env_reward".'
                )
            model = envs[TRAIN_ENV]
            runs = len(group)
            q_bytes = runs * model.n_states * model.n_actions * 8
            if q_bytes > MAX_Q_BYTES:
                raise ConfigError(
                    f"trainer 'tabular_q': {runs} runs x {model.n_states} states x "
                    f"{model.n_actions} actions of Q-values need {q_bytes / 2**30:.1f} GiB, more "
                    f"than the limit of {MAX_Q_BYTES / 2**30:.0f} GiB; use fewer seeds."
                )
            seen: set[str] = set()
            for t in group:
                if t.variant.name in seen:
                    continue
                seen.add(t.variant.name)
                try:
                    self._variant_tables(t.variant, envs)
                except RewardlabError as exc:
                    raise ConfigError(f"trainer 'tabular_q': {exc}") from exc

    @staticmethod
    def _models(common: Any) -> dict[str, TabularModel]:
        """The tabular models of the training env and every env variant, checked."""
        gamma = float(common.gamma)
        model = TabularModel.from_env_spec(common.env, gamma)
        envs = {TRAIN_ENV: model}
        for name, spec in common.env_variants.items():
            envs[name] = TabularModel.from_env_spec(spec, gamma, name)
            model.check_same_spaces(envs[name])
        for m in envs.values():
            if m.time_limit <= 0:
                raise InvalidParameterError(
                    f"{m.label} has no time limit; the tabular engine needs one to end evaluation "
                    "episodes. Set max_episode_steps on the env (EnvSpec(max_episode_steps=...))."
                )
        return envs

    def train(self, task: Any) -> RunResult:
        """Train one run (a batch of one)."""
        return self.train_batch([task])[0]

    def train_batch(self, tasks: list[Any]) -> list[RunResult]:
        """Train ``tasks`` together (grouped by everything but variant and seed), in order."""
        results: dict[int, RunResult] = {}
        groups: dict[str, list[int]] = {}
        for i, t in enumerate(tasks):
            groups.setdefault(_group_key(t), []).append(i)
        for idx in groups.values():
            start = time.perf_counter()
            try:
                results.update(self._train_group([tasks[i] for i in idx], idx))
            except Exception:
                err = traceback.format_exc()
                for i in idx:
                    results[i] = failed_result(tasks[i], start, err)
        return [results[i] for i in range(len(tasks))]

    def _train_group(self, tasks: list[Any], idx: list[int]) -> dict[int, RunResult]:
        start = time.perf_counter()
        common = tasks[0]
        cfg = TabularQConfig.from_hyperparams(common.hyperparams)
        budget, gamma, schedule = common.budget, float(common.gamma), common.schedule
        if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
            raise InvalidParameterError(
                f"tabular_q: budget must be a positive int, got {budget!r}."
            )
        envs = self._models(common)
        model = envs[TRAIN_ENV]
        _check_info_key(common.env, common.true_metric)
        out: dict[int, RunResult] = {}
        tables: dict[str, dict[str, RewardTable]] = {}  # variant -> env -> table
        for t in tasks:
            v = t.variant
            if v.name in tables:
                continue
            try:
                tables[v.name] = self._variant_tables(v, envs)
            except Exception:
                err = traceback.format_exc()
                tables[v.name] = {}
                for j, u in zip(idx, tasks, strict=True):
                    if u.variant.name == v.name:
                        out[j] = failed_result(u, start, err)
        live = [(i, t) for i, t in zip(idx, tasks, strict=True) if i not in out]
        if not live:
            return out
        variants = list(dict.fromkeys(t.variant.name for _, t in live))
        run_var = np.array([variants.index(t.variant.name) for _, t in live], dtype=np.int64)
        keys = np.empty(len(live), dtype=np.uint64)
        eval_keys = np.empty(len(live), dtype=np.uint64)
        for r, (_, t) in enumerate(live):
            k, e = run_keys(t.variant.name, [t.seed])
            keys[r], eval_keys[r] = k[0], e[0]
        batch = QLearningBatch(
            model,
            [tables[v][TRAIN_ENV] for v in variants],
            run_var,
            keys,
            budget=budget,
            gamma=gamma,
            learning_rate=cfg.learning_rate,
            epsilon=(cfg.epsilon_start, cfg.epsilon_end, cfg.decay_steps(budget)),
            initial_q=cfg.initial_q,
            log_windows=cfg.train_log_windows,
            engine=cfg.engine,
            threads=cfg.threads,
        )
        names = [tables[t.variant.name][TRAIN_ENV].names for _, t in live]
        eps = 0.0 if schedule.deterministic else cfg.eval_epsilon
        curves: list[list[EvalPoint]] = [[] for _ in live]
        for point in schedule.points(budget):
            batch.advance(point - batch.step)
            ev = batch.evaluate(
                model, [tables[v][TRAIN_ENV] for v in variants], eval_keys, schedule.episodes, eps
            )
            for r, p in enumerate(eval_points(ev, point, common.true_metric, names)):
                curves[r].append(p)
        finals: list[dict[str, EvalPoint]] = [{TRAIN_ENV: c[-1]} for c in curves]
        for env_name, m in envs.items():
            if env_name == TRAIN_ENV:
                continue
            ev = batch.evaluate(
                m, [tables[v][env_name] for v in variants], eval_keys, schedule.episodes, eps
            )
            for r, p in enumerate(eval_points(ev, budget, common.true_metric, names)):
                finals[r][env_name] = p
        wall = (time.perf_counter() - start) / len(live)
        hp = {**asdict(cfg), "epsilon_decay_steps": cfg.decay_steps(budget)}
        policy = batch.q.argmax(axis=2)
        for r, (i, t) in enumerate(live):
            out[i] = RunResult(
                variant=t.variant.name,
                seed=int(t.seed),
                status="finished",
                curve=curves[r],
                final=finals[r],
                train_episodes=_train_log(batch, r, names[r], budget),
                wall_time=wall,
                extra={
                    "trainer": self.name,
                    "engine": batch.engine,
                    **engine_info(),
                    "hyperparams": hp,
                    "time_limit": model.time_limit,
                    "greedy_policy": policy[r].tolist(),
                    # the loops detector's input: one episode of the final greedy policy
                    LOOPS_ROLLOUT_KEY: greedy_rollout(
                        model,
                        policy[r],
                        tables[t.variant.name][TRAIN_ENV].total,
                        np.random.default_rng([int(keys[r]) % 2**63, 2]),
                    ),
                },
            )
        return out

    @staticmethod
    def _variant_tables(v: Any, envs: dict[str, TabularModel]) -> dict[str, RewardTable]:
        where = f"variant {v.name!r}"
        if v.normalize is not None:
            raise ConfigError(
                f"{where}: normalize={v.normalize!r} cannot be used with the tabular engine: "
                "return scaling divides by a running statistic, so the reward of a transition "
                "changes during training and no fixed table represents it. Drop normalize for "
                "tabular studies (tabular Q-learning needs none), or use trainer 'sb3'."
            )
        clip = None if v.clip is None else check_bounds(tuple(v.clip), f"{where}: clip")
        reward = v.build_reward()
        return {name: tabulate_reward(reward, m, clip, where) for name, m in envs.items()}


def _train_log(
    batch: QLearningBatch, r: int, names: tuple[str, ...], budget: int
) -> list[dict[str, Any]]:
    n_windows = batch.win_n.shape[1]
    log = []
    for w in np.flatnonzero(batch.win_n[r]).tolist():
        n = int(batch.win_n[r, w])
        log.append(
            {
                "step": min(budget, -(-(w + 1) * budget // n_windows)),
                "episodes": n,
                "proxy_return": float(batch.win_raw[r, w]) / n,
                "env_return": float(batch.win_env[r, w]) / n,
                "length": float(batch.win_len[r, w]) / n,
                "term_returns": {
                    k: float(batch.win_terms[r, w, i]) / n for i, k in enumerate(names)
                },
            }
        )
    return log
