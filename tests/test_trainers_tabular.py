"""The vectorized tabular Q-learning engine: reference equality, semantics, learning, batching."""

from __future__ import annotations

import math
import sys

import gymnasium as gym
import numpy as np
import pytest

import rewardlab as rl
from rewardlab.errors import EnvInterfaceError, InvalidParameterError
from rewardlab.study import EnvSpec, EvalSchedule, RunTask, TrueMetric, VariantSpec
from rewardlab.study.trainers import TabularQTrainer, evaluate_policy, get_trainer
from rewardlab.study.trainers.rng import GOLDEN, MIX1, MIX2, stream_key, uniform, uniform_block
from rewardlab.study.trainers.tabular import eval_points, run_keys
from rewardlab.study.trainers.tabular_engine import EvalArrays, QLearningBatch
from rewardlab.study.trainers.tabular_model import TabularModel, env_time_limit, tabulate_reward
from rewardlab.study.types import EpisodeRecord, EvalPoint
from rewardlab.transition import Transition

try:
    import numba  # noqa: F401

    HAVE_NUMBA = True
except ImportError:
    HAVE_NUMBA = False

ENGINES = ["numpy", "numba"] if HAVE_NUMBA else ["numpy"]
FL4 = {"map_name": "4x4", "is_slippery": False}
GOAL4 = 15


def manhattan_potential(size: int, goal: int, scale: float):
    def phi(obs: np.ndarray) -> np.ndarray:
        s = np.asarray(obs)
        return -scale * (np.abs(s // size - goal // size) + np.abs(s % size - goal % size))

    return phi


def shaped_reward(size: int = 4, gamma: float = 0.9) -> rl.Reward:
    goal = size * size - 1
    return rl.Reward(
        {
            "task": rl.terms.EnvReward(),
            "shaping": rl.PotentialShaping(manhattan_potential(size, goal, 0.3), gamma=gamma),
            "alive": rl.terms.AliveBonus(-0.01),
        },
        weights={"shaping": 0.5},
    )


def task(variant, seed, env, **kw) -> RunTask:
    defaults = dict(
        env_variants={},
        budget=2000,
        schedule=EvalSchedule(every=1000, episodes=4),
        true_metric=TrueMetric("env_reward"),
        gamma=0.9,
        trainer="tabular_q",
        hyperparams={},
    )
    defaults.update(kw)
    return RunTask(variant=variant, seed=seed, env=env, **defaults)


# -- random streams ------------------------------------------------------------------------------
def splitmix64(seed: int, n: int) -> list[float]:
    """SplitMix64 written from its definition (Steele et al., 2014), as uniforms in [0, 1)."""
    mask, state, out = (1 << 64) - 1, seed, []
    for _ in range(n):
        state = (state + GOLDEN) & mask
        z = state
        z = ((z ^ (z >> 30)) * MIX1) & mask
        z = ((z ^ (z >> 27)) * MIX2) & mask
        out.append(((z ^ (z >> 31)) >> 11) * 2.0**-53)
    return out


def test_counter_stream_is_splitmix64():
    keys = np.array([stream_key("a", 1), 0, 2**64 - 1], dtype=np.uint64)
    block = uniform_block(keys, 0, 50)
    for i, k in enumerate(keys.tolist()):
        assert block[i].tolist() == splitmix64(int(k), 50)
    assert [float(uniform(keys, 7)[1])] == [block[1, 7]]
    assert stream_key("x", 1) != stream_key("x", 2)


# -- per-seed reference implementations, written plainly -------------------------------------------
def ref_action(q_row: np.ndarray, t: int, u, n_actions: int, eps0, eps1, decay) -> int:
    c = 4 * t + 1
    eps = eps0 + min(1.0, t / decay) * (eps1 - eps0)
    if u(c) < eps:
        return min(int(u(c + 1) * n_actions), n_actions - 1)
    best = max(q_row)
    ties = [b for b in range(n_actions) if q_row[b] == best]
    return ties[min(int(u(c + 1) * len(ties)), len(ties) - 1)]


def reference_on_gym(spec, reward, clip, variant, seed, budget, gamma, alpha, eps):
    """Q-learning stepping the real Gymnasium env through rl.wrap (a deterministic env)."""
    key = run_keys(variant, [seed])[0]

    def u(c: int) -> float:
        return float(uniform(key, c)[0])

    env = rl.wrap(spec.make(), reward, clip=clip, learner_gamma=gamma, lint=False)
    n_s, n_a = env.observation_space.n, env.action_space.n
    q = np.zeros((n_s, n_a))
    s, _ = env.reset(seed=seed)
    episodes, ret, length = [], 0.0, 0
    for t in range(budget):
        a = ref_action(q[s], t, u, n_a, *eps)
        s2, r, terminated, truncated, info = env.step(a)
        target = r if terminated else r + gamma * max(q[s2])
        q[s, a] = q[s, a] + alpha * (target - q[s, a])
        ret += info["reward_raw"]
        length += 1
        if terminated or truncated:
            episodes.append((t, ret, length, info["episode_reward_terms"]))
            ret, length = 0.0, 0
            s, _ = env.reset()
        else:
            s = s2
    return q, episodes


def reference_on_mdp(mdp, time_limit, reward, clip, variant, seed, budget, gamma, alpha, eps):
    """Q-learning simulating the MDP by inverse CDF on each row of P (any stochastic MDP)."""
    key = run_keys(variant, [seed])[0]

    def u(c: int) -> float:
        return float(uniform(key, c)[0])

    p, n_a = mdp.transitions, mdp.n_actions
    init_states = np.flatnonzero(mdp.initial > 0)
    init_cdf = np.cumsum(mdp.initial[init_states])

    def initial(x: float) -> int:
        j = int(np.searchsorted(init_cdf, x, side="right"))
        return int(init_states[min(j, init_states.size - 1)])

    def sample(s: int, a: int, x: float) -> int:
        lo, hi = p.indptr[s * n_a + a], p.indptr[s * n_a + a + 1]
        acc = 0.0
        for j in range(lo, hi):
            acc += p.data[j]
            if j == hi - 1 or acc > x:
                return j
        raise AssertionError("unreachable")

    q = np.zeros((mdp.n_states, n_a))
    s, ep_t = initial(u(0)), 0
    for t in range(budget):
        a = ref_action(q[s], t, u, n_a, *eps)
        j = sample(s, a, u(4 * t + 3))
        s2 = int(p.indices[j])
        terminated = bool(mdp.terminal[s2])
        tr = Transition.single(s, a, s2, float(mdp.transition_reward[j]), terminated, False)
        r = float(reward.evaluate(tr)[0][0])
        if clip is not None:
            r = min(max(r, clip[0]), clip[1])
        target = r if terminated else r + gamma * max(q[s2])
        q[s, a] = q[s, a] + alpha * (target - q[s, a])
        ep_t += 1
        if terminated or ep_t >= time_limit:
            s, ep_t = initial(u(4 * t + 4)), 0
        else:
            s = s2
    return q


@pytest.mark.parametrize("engine", ENGINES)
def test_engine_equals_reference_stepping_the_gym_env(engine):
    """Non-slippery FrozenLake with a 12-step limit: truncations, terminations, shaping, clip."""
    spec = EnvSpec(id="FrozenLake-v1", kwargs=FL4, max_episode_steps=12)
    gamma, alpha, eps, budget, clip = 0.9, 0.3, (1.0, 0.1, 1500), 3000, (-0.2, 0.6)
    reward = shaped_reward(4, gamma)
    model = TabularModel.from_env_spec(spec, gamma)
    assert model.time_limit == 12
    table = tabulate_reward(reward, model, clip, "test")
    seeds = [0, 1, 2]
    keys, _ = run_keys("shaped", seeds)
    batch = QLearningBatch(
        model,
        [table],
        np.zeros(3, np.int64),
        keys,
        budget=budget,
        gamma=gamma,
        learning_rate=alpha,
        epsilon=eps,
        log_windows=budget,
        engine=engine,
    )
    batch.advance(1234)
    batch.advance(budget - 1234)  # advancing in pieces changes nothing
    for r, seed in enumerate(seeds):
        q_ref, episodes = reference_on_gym(
            spec, reward, clip, "shaped", seed, budget, gamma, alpha, eps
        )
        assert np.array_equal(batch.q[r], q_ref)
        # one window per step: the engine's log holds every training episode exactly
        ends = np.flatnonzero(batch.win_n[r])
        assert ends.tolist() == [e[0] for e in episodes]
        assert batch.win_raw[r, ends].tolist() == [e[1] for e in episodes]
        assert batch.win_len[r, ends].tolist() == [e[2] for e in episodes]
        shaping = [e[3]["shaping"] for e in episodes]
        assert batch.win_terms[r, ends, 1].tolist() == shaping
    assert any(e[2] == 12 for e in episodes) and any(e[2] < 12 for e in episodes)


@pytest.mark.parametrize("engine", ENGINES)
def test_engine_equals_reference_on_a_slippery_mdp(engine):
    """Two start cells, slip 0.3, a 25-step limit: the engine equals a plain loop over P."""
    gamma, alpha, eps, budget = 0.95, 0.2, (0.9, 0.05, 2000), 4000
    mdp = rl.mdp.gridworld(["S..#", ".#.H", "S..G"], gamma=gamma, slip=0.3, step_reward=-0.02)
    model = TabularModel.from_mdp(mdp, time_limit=25)
    reward = rl.Reward(
        {
            "task": rl.terms.EnvReward(),
            "shaping": rl.PotentialShaping(rl.TablePotential(np.linspace(-1, 0, 10)), gamma=gamma),
        }
    )
    clip = (-0.5, 0.5)
    seeds = [5, 6]
    keys, _ = run_keys("v", seeds)
    batch = QLearningBatch(
        model,
        [tabulate_reward(reward, model, clip, "t")],
        np.zeros(2, np.int64),
        keys,
        budget=budget,
        gamma=gamma,
        learning_rate=alpha,
        epsilon=eps,
        engine=engine,
    )
    batch.advance(budget)
    for r, seed in enumerate(seeds):
        q_ref = reference_on_mdp(mdp, 25, reward, clip, "v", seed, budget, gamma, alpha, eps)
        assert np.array_equal(batch.q[r], q_ref)


# -- simulation semantics ------------------------------------------------------------------------
def test_simulation_equals_gym_steps_on_nonslippery_frozenlake():
    spec = EnvSpec(id="FrozenLake-v1", kwargs={"map_name": "8x8", "is_slippery": False})
    model = TabularModel.from_env_spec(spec, 0.99)
    env = spec.make()
    rng = np.random.default_rng(0)
    checked = 0
    for s in np.flatnonzero(~model.terminal).tolist():
        for a in range(4):
            env.reset(seed=0)
            env.unwrapped.s = s
            s2, r, terminated, truncated, _ = env.step(a)
            e = model.sample_entries(np.array([s]), np.array([a]), rng.random(1))[0]
            assert (model.indices[e], model.env_reward[e], model.terminal[s2]) == (
                s2,
                r,
                terminated,
            )
            checked += 1
    assert checked == 4 * int((~model.terminal).sum())
    # whole trajectories with resets and truncation: one action sequence, both simulators
    env = gym.make("FrozenLake-v1", map_name="8x8", is_slippery=False, max_episode_steps=30)
    model = TabularModel.from_env_spec(
        EnvSpec(
            id="FrozenLake-v1",
            kwargs={"map_name": "8x8", "is_slippery": False},
            max_episode_steps=30,
        ),
        0.99,
    )
    actions = rng.choice(4, size=3000, p=[0.1, 0.4, 0.4, 0.1])
    obs, _ = env.reset(seed=1)
    s, t, ends = int(model.sample_initial(np.array([0.3]))[0]), 0, {"term": 0, "trunc": 0}
    for a in actions.tolist():
        assert s == obs
        obs, r, terminated, truncated, _ = env.step(a)
        e = int(model.sample_entries(np.array([s]), np.array([a]), np.array([0.5]))[0])
        t += 1
        sim = (
            int(model.indices[e]),
            float(model.env_reward[e]),
            bool(model.terminal[model.indices[e]]),
            t >= model.time_limit,
        )
        assert sim == (obs, r, terminated, truncated)
        if terminated or truncated:
            ends["term" if terminated else "trunc"] += 1
            obs, _ = env.reset()
            s, t = int(model.sample_initial(np.array([0.7]))[0]), 0
        else:
            s = int(model.indices[e])
    assert ends["term"] > 10 and ends["trunc"] > 3


def test_slippery_frequencies_match_gymnasium_P():
    """200,000 draws per (s, a); every frequency within 5 binomial standard deviations of P."""
    env = gym.make("FrozenLake-v1", map_name="4x4", is_slippery=True)
    model = TabularModel.from_env_spec(EnvSpec(id="FrozenLake-v1", kwargs={"map_name": "4x4"}), 0.9)
    n = 200_000
    u = uniform_block(np.array([stream_key("freq")], np.uint64), 0, n)[0]
    worst = 0.0
    for s in np.flatnonzero(~model.terminal).tolist():
        for a in range(4):
            expected: dict[int, float] = {}
            for prob, s2, _, _ in env.unwrapped.P[s][a]:
                expected[s2] = expected.get(s2, 0.0) + prob
            nxt = model.indices[model.sample_entries(np.full(n, s), np.full(n, a), u)]
            counts = np.bincount(nxt, minlength=16)
            assert set(np.flatnonzero(counts).tolist()) == set(expected)
            for s2, prob in expected.items():
                z = abs(counts[s2] / n - prob) / math.sqrt(prob * (1 - prob) / n)
                worst = max(worst, z)
    assert worst < 5.0


def test_time_limit_is_the_smallest_in_the_wrapper_chain():
    spec = EnvSpec(id="FrozenLake-v1", kwargs=FL4, max_episode_steps=500)
    assert env_time_limit(spec.make()) == 100  # FrozenLake's own limit still applies
    assert TabularModel.from_env_spec(spec, 0.9).time_limit == 100


def test_final_evaluation_equals_evaluate_policy_on_the_gym_env():
    """Deterministic env: the engine's greedy rollouts are the env's own episodes."""
    spec = EnvSpec(id="FrozenLake-v1", kwargs=FL4, max_episode_steps=20)
    variant = VariantSpec("shaped", shaped_reward(4, 0.9))
    shifted = EnvSpec(
        id="FrozenLake-v1",
        kwargs={"desc": ["SFFF", "FFFH", "FHFH", "HFFG"], "is_slippery": False},
        max_episode_steps=20,
    )
    finals = []
    for budget, metric in (
        (300, TrueMetric("success", threshold=0.7)),
        (3000, TrueMetric("env_reward")),
    ):
        res = TabularQTrainer().train(
            task(
                variant,
                4,
                spec,
                budget=budget,
                true_metric=metric,
                env_variants={"shifted": shifted},
            )
        )
        assert res.status == "finished", res.error
        greedy = res.extra["greedy_policy"]
        for name, env_spec in (("train", spec), ("shifted", shifted)):
            ref = evaluate_policy(env_spec, variant, greedy.__getitem__, 4, 4, metric, budget, 0.9)
            assert res.final[name] == ref
            finals.append(res.final[name])
    assert len({(p.episode_length, p.proxy_return) for p in finals}) > 1  # different policies


def test_direct_metrics_equal_true_metric_on_episode_records():
    rng = np.random.default_rng(3)
    r, m = 3, 7
    ev = EvalArrays(
        proxy=rng.normal(size=(r, m)),
        env=rng.integers(0, 2, (r, m)).astype(float),
        length=rng.integers(1, 9, (r, m)),
        terminated=rng.random((r, m)) < 0.6,
        truncated=rng.random((r, m)) < 0.4,
        terms=rng.normal(size=(r, m, 2)),
    )
    names = [("a", "b"), ("a", "b"), ("a",)]
    for metric in (
        TrueMetric("success", threshold=0.5),
        TrueMetric("success", threshold=1.0),
        TrueMetric("env_reward"),
    ):
        got = eval_points(ev, 10, metric, names)
        for i in range(r):
            eps = [
                EpisodeRecord(
                    float(ev.env[i, j]),
                    float(ev.proxy[i, j]),
                    int(ev.length[i, j]),
                    bool(ev.terminated[i, j]),
                    bool(ev.truncated[i, j]),
                    {k: float(ev.terms[i, j, c]) for c, k in enumerate(names[i])},
                )
                for j in range(m)
            ]
            assert got[i] == EvalPoint.from_episodes(10, eps, metric)


# -- learning ------------------------------------------------------------------------------------
def test_learns_the_optimal_policy_on_a_small_grid():
    """Deterministic grid, α = 1: Q-learning becomes asynchronous value iteration and reaches Q*."""
    gamma = 0.9
    mdp = rl.mdp.gridworld(["S..#.", ".#...", "...#G", ".H..."], gamma=gamma, step_reward=-0.01)
    model = TabularModel.from_mdp(mdp, time_limit=40)
    table = tabulate_reward(rl.Reward({"task": rl.terms.EnvReward()}), model, None, "grid")
    keys, _ = run_keys("sparse", [0, 1, 2, 3])
    batch = QLearningBatch(
        model,
        [table],
        np.zeros(4, np.int64),
        keys,
        budget=30_000,
        gamma=gamma,
        learning_rate=1.0,
        epsilon=(1.0, 0.2, 10_000),
    )
    batch.advance(30_000)
    vi = rl.mdp.value_iteration(mdp, epsilon=1e-10)
    q_star = rl.mdp.q_values(mdp, vi.values)
    optimal = rl.mdp.optimal_action_sets(q_star, tol=1e-9)
    live = np.flatnonzero(~mdp.terminal)
    for r in range(4):
        greedy = batch.q[r].argmax(axis=1)
        assert optimal[live, greedy[live]].all()
        np.testing.assert_allclose(batch.q[r][live], q_star[live], rtol=0, atol=1e-9)


def test_trainer_reaches_the_goal_on_frozenlake_and_matches_value_iteration():
    spec = EnvSpec(id="FrozenLake-v1", kwargs=FL4)
    sparse = VariantSpec("sparse", {"terms": {"task": {"type": "env_reward"}}})
    tasks = [
        task(sparse, s, spec, budget=4000, gamma=0.95, hyperparams={"learning_rate": 0.5})
        for s in range(4)
    ]
    results = get_trainer("tabular_q").train_batch(tasks)
    mdp = spec.tabular(gamma=0.95)
    vi = rl.mdp.value_iteration(mdp, epsilon=1e-10)
    optimal = rl.mdp.optimal_action_sets(rl.mdp.q_values(mdp, vi.values), tol=1e-9)
    path = [0, 4, 8, 9, 10, 14, 13]  # states an optimal policy visits (the two shortest paths)
    for res in results:
        assert res.status == "finished", res.error
        assert [p.step for p in res.curve] == [1000, 2000, 3000, 4000]
        assert res.final["train"].true_metric == 1.0
        assert res.final["train"].episode_length == 6.0
        on_path = [s for s in path if s in _visited(res.extra["greedy_policy"], mdp)]
        assert all(optimal[s, res.extra["greedy_policy"][s]] for s in on_path)
        log = res.train_episodes
        assert sum(e["episodes"] for e in log) > 100 and log[-1]["step"] <= 4000
        assert set(log[0]["term_returns"]) == {"task"}


def _visited(policy: list[int], mdp) -> set[int]:
    s, seen = 0, set()
    while s not in seen and not mdp.terminal[s]:
        seen.add(s)
        row = mdp.transitions[s * mdp.n_actions + policy[s]]
        s = int(row.indices[0])
    return seen


# -- batching, engines, failures -----------------------------------------------------------------
def _comparable(res) -> dict:
    d = res.to_dict()
    d.pop("wall_time")
    return d


def test_a_seed_alone_equals_the_same_seed_in_a_batch():
    spec = EnvSpec(id="FrozenLake-v1", kwargs={"map_name": "4x4"})
    a = VariantSpec("sparse", {"terms": {"task": {"type": "env_reward"}}})
    b = VariantSpec("shaped", shaped_reward(4, 0.9), clip=(-1.0, 1.0))
    shifted = {
        "map": EnvSpec(id="FrozenLake-v1", kwargs={"desc": ["SFFF", "FFFH", "FHFH", "HFFG"]})
    }
    alone = TabularQTrainer().train(task(b, 3, spec, env_variants=shifted))
    batch = TabularQTrainer().train_batch(
        [task(v, s, spec, env_variants=shifted) for v in (a, b) for s in (1, 2, 3)]
    )
    assert alone.status == "finished", alone.error
    assert _comparable(batch[5]) == _comparable(alone)
    assert _comparable(batch[0]) != _comparable(batch[1])  # the seeds differ


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba (extra 'fast') is not installed")
def test_numpy_path_equals_numba_path_for_any_thread_count():
    spec = EnvSpec(id="FrozenLake-v1", kwargs={"map_name": "8x8"})
    variants = [
        VariantSpec("sparse", {"terms": {"task": {"type": "env_reward"}}}),
        VariantSpec("shaped", shaped_reward(8, 0.99)),
    ]
    schedule = EvalSchedule(every=2500, episodes=20, deterministic=False)
    results = []
    for hp in ({"engine": "numpy"}, {"engine": "numba"}, {"engine": "numba", "threads": 3}):
        tasks = [
            task(v, s, spec, budget=5000, gamma=0.99, schedule=schedule, hyperparams=hp)
            for v in variants
            for s in (0, 1)
        ]
        results.append(TabularQTrainer().train_batch(tasks))
    for x, y, z in zip(*results, strict=True):
        assert (x.extra["engine"], y.extra["engine"], z.extra["engine"]) == ("numpy",) + (
            "numba",
        ) * 2
        dx, dy, dz = (_comparable(res) for res in (x, y, z))
        for d in (dx, dy, dz):
            d["extra"].pop("engine")
            d["extra"]["hyperparams"].pop("engine")
            d["extra"]["hyperparams"].pop("threads")
        assert dx == dy == dz


def test_refused_variants_fail_alone_and_name_the_cause():
    spec = EnvSpec(id="FrozenLake-v1", kwargs=FL4)
    ok = VariantSpec("ok", {"terms": {"task": {"type": "env_reward"}}})
    smooth = VariantSpec(
        "smooth", rl.Reward({"task": rl.terms.EnvReward(), "smooth": rl.terms.ActionSmoothness()})
    )
    normalized = VariantSpec(
        "norm",
        {"terms": {"task": {"type": "env_reward"}}},
        normalize={"type": "return_scaling", "gamma": 0.9},
    )
    info = VariantSpec("info", rl.Reward({"bonus": rl.terms.SuccessBonus("is_success")}))
    timed = VariantSpec(
        "timed", rl.Reward({"f": rl.terms.base.FunctionTerm(lambda tr: tr.t.astype(float))})
    )
    tpot = VariantSpec(
        "tpot",
        rl.Reward(
            {"phi": rl.PotentialShaping(rl.TimePotential(lambda obs, t: -t.astype(float)), 0.9)}
        ),
    )
    variants = [ok, smooth, normalized, info, timed, tpot]
    res = TabularQTrainer().train_batch([task(v, 0, spec) for v in variants])
    assert [r.status for r in res] == ["finished"] + ["failed"] * 5
    expected = [
        "non-Markovian",
        "normalize=",
        "reads the env's info",
        "reads the episode step t",
        "time-dependent potential",
    ]
    for r, text in zip(res[1:], expected, strict=True):
        assert text in r.error and (r.variant in r.error) and "Traceback" in r.error
        assert "sb3" in r.error


def test_env_failures_fail_every_run_of_the_group():
    sparse = VariantSpec("ok", {"terms": {"task": {"type": "env_reward"}}})
    res = TabularQTrainer().train_batch(
        [task(sparse, s, EnvSpec(id="CartPole-v1")) for s in (0, 1)]
    )
    assert [r.status for r in res] == ["failed", "failed"]
    assert "EnvInterfaceError" in res[0].error and "'sb3'" in res[0].error
    spec = EnvSpec(id="FrozenLake-v1", kwargs=FL4)
    other = {"big": EnvSpec(id="FrozenLake-v1", kwargs={"map_name": "8x8"})}
    res = TabularQTrainer().train(task(sparse, 0, spec, env_variants=other))
    assert res.status == "failed" and "same state and action spaces" in res.error
    res = TabularQTrainer().train(task(sparse, 0, spec, true_metric=TrueMetric("success", "prob")))
    assert res.status == "failed" and "reads info['prob']" in res.error  # the engine has no info
    res = TabularQTrainer().train(task(sparse, 0, spec, hyperparams={"learnin_rate": 0.1}))
    assert res.status == "failed" and "learnin_rate" in res.error and "learning_rate" in res.error


def test_engine_argument_is_validated():
    model = TabularModel.from_mdp(rl.mdp.gridworld(["S.G"], gamma=0.9), time_limit=5)
    table = tabulate_reward(rl.Reward({"task": rl.terms.EnvReward()}), model, None, "t")
    with pytest.raises(InvalidParameterError, match="engine must be one of"):
        QLearningBatch(
            model,
            [table],
            np.zeros(1, np.int64),
            np.ones(1, np.uint64),
            budget=10,
            gamma=0.9,
            learning_rate=0.1,
            epsilon=(1, 0, 5),
            engine="jax",
        )
    no_limit = TabularModel.from_mdp(rl.mdp.gridworld(["S.G"], gamma=0.9), time_limit=None)
    batch = QLearningBatch(
        no_limit,
        [table],
        np.zeros(1, np.int64),
        np.ones(1, np.uint64),
        budget=10,
        gamma=0.9,
        learning_rate=0.1,
        epsilon=(1, 0, 5),
    )
    with pytest.raises(InvalidParameterError, match="max_episode_steps"):
        batch.evaluate(no_limit, [table], np.ones(1, np.uint64), 2)
    with pytest.raises(EnvInterfaceError, match="Discrete observation"):
        TabularModel.from_env_spec(EnvSpec(id="rewardlab/TomatoWatering-v0"), 0.9)


def test_without_numba_auto_uses_numpy_and_numba_names_the_extra(monkeypatch):
    from rewardlab.errors import MissingExtraError
    from rewardlab.study.trainers.tabular_engine import resolve_engine

    monkeypatch.setitem(sys.modules, "numba", None)  # as if not installed
    assert resolve_engine("auto") == "numpy"
    with pytest.raises(MissingExtraError, match=r"rewardlab\[fast\]"):
        resolve_engine("numba")
    spec = EnvSpec(id="FrozenLake-v1", kwargs=FL4)
    res = TabularQTrainer().train(
        task(VariantSpec("ok", {"terms": {"task": {"type": "env_reward"}}}), 0, spec)
    )
    assert res.status == "finished" and res.extra["engine"] == "numpy"
