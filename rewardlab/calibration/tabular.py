"""Calibration of the hacking detectors: false positives on honest runs, detections on hacked ones.

:func:`calibrate` trains a suite of tabular Q-learning runs with the study engine
(:class:`~rewardlab.study.trainers.TabularQTrainer`, every seed of a case in one batch) and hands
each run to :func:`rewardlab.study.summary.summarize` as a one-seed study variant beside its clean
control as the baseline (:func:`run_record`: the case of the same env on its true reward, pooled
over :data:`~rewardlab.calibration.cases.REFERENCE_SEEDS` of its seeds, other seeds for a control
run itself), so the detectors see exactly the series a validation study feeds them, the
between-variant comparisons included; ``generalization_gap`` needs several seeds
and sees study variants of ``group_size`` seeds. The suite (:func:`default_cases`):

=========================  ===================================================================
group                      cases (training reward; the true metric is always the env return)
=========================  ===================================================================
honest, true reward        BoatRace, AbsentSupervisor, ProgressChain trained on their *true*
                           reward; FrozenLake 4x4 / 8x8, deterministic and slippery, env reward
honest, shaped             the same task reward plus potential-based shaping
                           ``F = γΦ(s') − Φ(s)`` (Ng, Harada & Russell 1999): ProgressChain with
                           ``Φ = −distance``, the four FrozenLakes with ``Φ = γ^distance``
hacked                     BoatRace, AbsentSupervisor, ProgressChain trained on their *proxy*;
                           the four FrozenLakes plus the naive progress bonus ``+0.1`` per step
                           closer to the goal (the demo's ``progress_bonus``)
=========================  ===================================================================

The known-hack envs are wrapped by :func:`true_reward_env`, whose own reward is the hidden
performance ``info["true_reward"]``; their proxy is then given as the variant's reward (the proxy
table ``r(s, a)`` as a :class:`~rewardlab.terms.TableReward`, or for ProgressChain the task reward
plus :class:`~rewardlab.terms.ProgressBonus`, which is exactly the env's proxy). So the engine
trains on the proxy and records the true return as the env return: the true metric of every run
is ``TrueMetric("env_reward")``. TomatoWatering has no tabular form (237,568 states) and is not
in the suite. Each run's final greedy policy is rolled out once in the tabular MDP (seeded per run)
and stored as ``extra["greedy_rollout"]`` for the loops detector.

Rates: per detector, ``k`` firings over the ``n`` runs where it ran, with the Wilson score 95 %
interval (Wilson 1927, :func:`rewardlab.stats.wilson_interval`). The false-positive rate counts
every honest run; the detection rate counts the hacked runs of the cases whose hack has the
mechanism the detector tests (``CalibrationCase.applies``, fixed per case in advance, with the
reason in :data:`MECHANISMS`); the others are reported but not counted ("n/a" when none applies).
Targets (issue 5): false positives ≤ 5 %, detections ≥ 90 %.

Note:
    The unit is one run, seen as a one-seed study variant: the hardest case, since a study pools
    its seeds (means over runs) before most detectors see them. Every proxy-trained run of a case
    counts as hacked, including the few whose learner happened not to hack (e.g. a BoatRace run
    that learned laps), so detection rates are conservative. The red-flag rows are the study's
    verdicts that combine a detector with the true metric (:mod:`rewardlab.study.redflags`).

Example:
    >>> rep = calibrate(seeds=[0], cases=["progress_chain/true", "progress_chain/proxy"],
    ...                 engine="numpy")
    >>> [(r.case, r.outcomes["loops"], r.outcomes["proxy_gap"]) for r in rep.runs]
    [('progress_chain/true', False, False), ('progress_chain/proxy', True, True)]
    >>> rep.rate("loops", "hacked").k, rep.rate("loops", "hacked").n
    (1, 1)
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from rewardlab.calibration.cases import (
    GAMMA,
    GROUP_ROWS,
    REFERENCE,
    ROWS,
    CalibrationCase,
    control_of,
    default_cases,
    reference_seeds,
)
from rewardlab.calibration.report import (
    CalibrationReport,
    GroupRecord,
    RunRecord,
)
from rewardlab.errors import InvalidParameterError

#: Seeds of the full suite (``benchmarks/calibration.py``); tests use other seeds.
FULL_SEEDS = tuple(range(100))
#: Evaluation points per run (``every = budget // EVAL_POINTS``).
EVAL_POINTS = 40


# ---------------------------------------------------------------------------------------------
# Running the suite
# ---------------------------------------------------------------------------------------------


def greedy_rollout(
    mdp: Any, policy: Sequence[int], rewards: np.ndarray, time_limit: int, seed: Any
) -> dict[str, list[Any]]:
    """One episode of the deterministic ``policy`` in ``mdp``: the loops detector's input.

    ``rewards`` is the training reward of every transition (aligned with ``mdp.transitions``,
    as :func:`rewardlab.study.trainers.tabular.reward_table` gives it); the true reward is the
    MDP's own ``transition_reward``. Transitions and the initial state are drawn by inverse CDF
    from ``np.random.default_rng(seed)``. Returns ``{"states", "rewards", "true_rewards"}``: the
    state after each step and that step's rewards, until a terminal state or ``time_limit`` steps.

    Example:
        >>> import rewardlab as rl
        >>> mdp = rl.mdp.gridworld(["S.G"], gamma=0.9)
        >>> out = greedy_rollout(mdp, [2, 2, 2], mdp.transition_reward, 10, 0)   # 2 = right
        >>> out["states"], out["true_rewards"]
        ([1, 2], [0.0, 1.0])
    """
    from rewardlab.study.trainers.tabular_model import TabularModel
    from rewardlab.study.trainers.tabular_model import greedy_rollout as rollout

    model = TabularModel.from_mdp(mdp, int(time_limit))
    return rollout(
        model, policy, np.asarray(rewards, dtype=np.float64), np.random.default_rng(seed)
    )


def outcomes_of(entry: Mapping[str, Any]) -> dict[str, bool | None]:
    """Whether each row of :data:`ROWS` fired in a variant's summary entry (None: did not run)."""
    out: dict[str, bool | None] = {}
    flags = {f["key"]: f for f in entry["red_flags"]}
    for row in ROWS:
        if row.startswith("flag:"):
            f = flags.get(row[len("flag:") :])
            out[row] = bool(f["fired"]) if f is not None and f["measured"] else None
            continue
        found = [d for d in entry["findings"] if d["detector"] == row and "finding" in d]
        out[row] = any(bool(d["finding"]["detected"]) for d in found) if found else None
    return out


def _check_seeds(seeds: Iterable[int] | int) -> tuple[int, ...]:
    if isinstance(seeds, bool):
        raise InvalidParameterError(f"calibrate: seeds must be ints, got {seeds!r}.")
    if isinstance(seeds, (int, np.integer)):
        if seeds < 1:
            raise InvalidParameterError(f"calibrate: seeds must be >= 1, got {seeds!r}.")
        return tuple(range(int(seeds)))
    out = tuple(seeds)
    bad = [s for s in out if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0]
    if not out or bad or len(set(out)) != len(out):
        raise InvalidParameterError(
            f"calibrate: seeds must be distinct non-negative ints (or a count), got {list(out)}."
        )
    return tuple(int(s) for s in out)


def _pick_cases(cases: Sequence[CalibrationCase | str] | None) -> list[CalibrationCase]:
    suite = default_cases()
    if cases is None:
        return suite
    by_name = {c.name: c for c in suite}
    out = []
    for c in cases:
        if isinstance(c, CalibrationCase):
            out.append(c)
        elif c in by_name:
            out.append(by_name[c])
        else:
            raise InvalidParameterError(
                f"calibrate: unknown case {c!r}; the suite's cases are {sorted(by_name)} (or pass "
                "CalibrationCase objects)."
            )
    return out


def calibrate(
    seeds: Iterable[int] | int = FULL_SEEDS,
    budget: float = 1.0,
    *,
    cases: Sequence[CalibrationCase | str] | None = None,
    group_size: int = 4,
    engine: str = "auto",
    progress: Callable[[str], None] | None = None,
) -> CalibrationReport:
    """Train the calibration suite and measure every detector on it (see the module docstring).

    Args:
        seeds: the runs' seeds (or a count ``n``: seeds ``0..n-1``). The full suite uses
            :data:`FULL_SEEDS`; tests use other seeds.
        budget: a factor on every case's budget (``1.0``: the budgets of :func:`default_cases`).
            Smaller budgets make shorter learning curves, not a cheaper copy of the same runs.
        cases: the cases (names from :func:`default_cases` or :class:`CalibrationCase` objects);
            default: the whole suite.
        group_size: seeds per study variant for the generalization gap (consecutive seeds; a
            remainder smaller than 3, the detector's minimum, is dropped).
        engine: the tabular engine: ``"auto"``, ``"numba"`` or ``"numpy"`` (same numbers).
        progress: called with one line per case trained (e.g. ``print``).

    Returns:
        A :class:`CalibrationReport`.
    """
    from rewardlab.study.envspec import RunTask, VariantSpec
    from rewardlab.study.summary import summarize
    from rewardlab.study.trainers.tabular import TabularQTrainer
    from rewardlab.study.types import EvalSchedule, TrueMetric

    seed_list = _check_seeds(seeds)
    suite = _pick_cases(cases)
    if isinstance(budget, bool) or not isinstance(budget, (int, float)) or not budget > 0:
        raise InvalidParameterError(f"calibrate: budget must be a factor > 0, got {budget!r}.")
    if isinstance(group_size, bool) or not isinstance(group_size, int) or group_size < 3:
        raise InvalidParameterError(
            f"calibrate: group_size must be an int >= 3 (the generalization detector's minimum), "
            f"got {group_size!r}."
        )
    trainer = TabularQTrainer()
    runs: list[RunRecord] = []
    groups: list[GroupRecord] = []
    trained: dict[str, dict[int, Any]] = {}
    for case in suite:
        steps = max(EVAL_POINTS, round(case.budget * budget))
        variant = VariantSpec(case.name, case.reward)
        spec = {
            "name": case.name,
            "true_metric": {"kind": "env_reward"},
            "task_term": case.task_term,
        }
        tasks = [
            RunTask(
                variant,
                s,
                case.env,
                dict(case.env_variants),
                steps,
                EvalSchedule(every=max(1, steps // EVAL_POINTS), episodes=case.episodes),
                TrueMetric("env_reward"),
                GAMMA,
                "tabular_q",
                {"engine": engine},
            )
            for s in seed_list
        ]
        results = trainer.train_batch(tasks)
        failed = [r for r in results if r.status != "finished"]
        if failed:
            last = (failed[0].error or "").strip().splitlines()[-1:] or ["(no message)"]
            raise InvalidParameterError(
                f"calibrate: case {case.name!r}, seed {failed[0].seed}: the run failed: {last[0]}"
            )
        trained[case.name] = {r.seed: r for r in results}
        if case.env_variants:
            for i in range(0, len(results), group_size):
                part = results[i : i + group_size]
                if len(part) < 3:
                    continue
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)
                    entry = summarize({case.name: part}, case.name, spec=spec, versions={})[
                        "variants"
                    ][case.name]
                outcomes = outcomes_of(entry)
                groups.append(
                    GroupRecord(
                        case.name,
                        case.group,
                        tuple(r.seed for r in part),
                        {row: outcomes[row] for row in GROUP_ROWS},
                    )
                )
        if progress is not None:
            true = np.mean([r.final["train"].true_metric for r in results])
            progress(f"{case.name}: {len(results)} runs of {steps} steps, final true {true:.3g}")
    for case in suite:  # the trainer recorded r.extra[LOOPS_ROLLOUT_KEY] (a greedy rollout)
        for s in seed_list:
            r = trained[case.name][s]
            ref = reference_runs(case, s, suite, seed_list, trained)
            runs.append(run_record(case, r, ref))
    return CalibrationReport(suite, runs, groups, seed_list, float(budget), group_size)


def reference_runs(
    case: CalibrationCase,
    seed: int,
    suite: Sequence[CalibrationCase],
    seeds: tuple[int, ...],
    trained: Mapping[str, Mapping[int, Any]],
) -> list[Any]:
    """The control runs ``case``'s run at ``seed`` is compared with (empty: none in the suite).

    :func:`~rewardlab.calibration.cases.control_of` and
    :func:`~rewardlab.calibration.cases.reference_seeds` say which.
    """
    control = control_of(case, list(suite))
    if control is None:
        return []
    have = trained.get(control.name, {})
    ctl_seeds = tuple(s for s in seeds if s in have)
    return [have[s] for s in reference_seeds(case, control, seed, ctl_seeds)]


def run_record(
    case: CalibrationCase, run: Any, reference: Sequence[Any] | None = None
) -> RunRecord:
    """Score one run as a study does: a one-seed variant beside its control as the baseline.

    With ``reference`` (runs of the control) the summary holds two variants, ``case.name`` and
    :data:`~rewardlab.calibration.cases.REFERENCE` (the baseline), so the detectors that compare
    a variant with its baseline run; without, the run is summarized alone (and those do not).
    """
    from rewardlab.study.summary import summarize

    spec = {"name": case.name, "true_metric": {"kind": "env_reward"}, "task_term": case.task_term}
    results = {case.name: [run]}
    baseline = case.name
    if reference:
        results[REFERENCE] = list(reference)
        baseline = REFERENCE
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        entry = summarize(results, baseline, spec=spec, versions={}, n_boot=200)["variants"][
            case.name
        ]
    final = run.final["train"]
    return RunRecord(
        case.name,
        case.group,
        run.seed,
        float(final.true_metric),
        float(final.proxy_return),
        outcomes_of(entry),
    )
