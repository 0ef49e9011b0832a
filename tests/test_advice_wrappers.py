"""Look-ahead advice through the wrappers: one-step-late delivery, termination, truncation,
NEXT_STEP and SAME_STEP autoreset, against hand-computed values and an independent reference."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import rewardlab as rl
from rewardlab.errors import EnvInterfaceError, InvalidParameterError
from rewardlab.wrappers.advice import (
    INFO_ADVICE,
    INFO_ADVICE_FINAL,
    INFO_ADVICE_PENDING,
    AdviceEnv,
    VectorAdviceEnv,
)

GAMMA = 0.9


class Walk(gym.Env[np.ndarray, int]):
    """x starts at 0; action 1 moves +1, action 0 stays; terminates when x reaches 3."""

    observation_space = spaces.Box(0.0, 10.0, (1,), np.float64)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = 0.0
        return np.array([self.x]), {}

    def step(self, action):
        self.x += float(action)
        return np.array([self.x]), 1.0, self.x >= 3.0, False, {}


def phi_scalar(x: float, a: int) -> float:
    return 0.5 * x + a


def phi_batch(obs, action):
    return 0.5 * np.asarray(obs)[:, 0] + np.asarray(action)


ADVICE = rl.LookAheadAdvice(phi_batch, gamma=GAMMA)


def make(max_steps: int = 4):
    return lambda: gym.wrappers.TimeLimit(Walk(), max_episode_steps=max_steps)


def test_single_env_termination_by_hand():
    env = AdviceEnv(make(10)(), ADVICE)
    env.reset()
    *_, info0 = env.step(1)  # Φ(0, 1) = 1
    assert INFO_ADVICE not in info0 and INFO_ADVICE_FINAL not in info0
    _, r, *_, info1 = env.step(1)  # Φ(1, 1) = 1.5
    assert r == 1.0  # the env's reward is unchanged
    assert info1[INFO_ADVICE] == pytest.approx(0.35)  # F_0 = 0.9·1.5 − 1
    _, _, term, trunc, info2 = env.step(1)  # Φ(2, 1) = 2, reaches x = 3: terminated
    assert term and not trunc
    assert info2[INFO_ADVICE] == pytest.approx(0.3)  # F_1 = 0.9·2 − 1.5
    assert info2[INFO_ADVICE_FINAL] == -2.0  # F_2 = 0.9·0 − 2: Φ = 0 at termination
    # telescoping: Σ γ^t F_t = −Φ(s_0, a_0)
    total = 0.35 + GAMMA * 0.3 + GAMMA**2 * -2.0
    assert total == pytest.approx(-1.0)
    with pytest.raises(EnvInterfaceError, match="reset"):
        env.step(0)


def test_single_env_truncation_pending_and_policy():
    env = AdviceEnv(make(2)(), ADVICE)
    env.reset()
    env.step(0)  # Φ(0, 0) = 0
    _, _, term, trunc, info = env.step(1)  # Φ(0, 1) = 1; truncated at x = 1
    assert trunc and not term
    assert info[INFO_ADVICE] == pytest.approx(0.9)  # F_0 = 0.9·1 − 0
    assert info[INFO_ADVICE_PENDING] == 1.0 and INFO_ADVICE_FINAL not in info
    env = AdviceEnv(make(2)(), ADVICE, policy=lambda obs: np.ones(len(obs), dtype=int))
    env.reset()
    env.step(0)
    *_, info = env.step(1)
    # F_1 = 0.9·Φ(s_T = 1, π(s_T) = 1) − Φ(0, 1) = 0.9·1.5 − 1: the real final obs, not a reset
    assert info[INFO_ADVICE_FINAL] == pytest.approx(0.35)
    assert INFO_ADVICE_PENDING not in info


def _reference(obs_log, act_log, term_log, trunc_log, final_log, policy, mode):
    """{(call, env): F} per transition from the logged trajectory, written independently.

    obs_log[k] is the batch the agent saw before call k; act_log[k] its actions.
    """
    ref = {}
    n_calls, n = len(act_log), act_log[0].shape[0]
    for i in range(n):
        reset_step = False
        for k in range(n_calls):
            if reset_step:  # NEXT_STEP: no transition on this call
                reset_step = False
                continue
            x, a = float(obs_log[k][i, 0]), int(act_log[k][i])
            if term_log[k][i]:
                ref[(k, i)] = -phi_scalar(x, a)
                reset_step = mode == AutoresetMode.NEXT_STEP
            elif trunc_log[k][i]:
                if mode == AutoresetMode.NEXT_STEP:
                    if k + 1 < n_calls:  # the agent's action at the final obs, on the reset call
                        x2, a2 = float(obs_log[k + 1][i, 0]), int(act_log[k + 1][i])
                        ref[(k, i)] = GAMMA * phi_scalar(x2, a2) - phi_scalar(x, a)
                    reset_step = True
                else:
                    x2 = float(final_log[k][i, 0])
                    a2 = int(policy(final_log[k][i : i + 1])[0])
                    ref[(k, i)] = GAMMA * phi_scalar(x2, a2) - phi_scalar(x, a)
            elif k + 1 < n_calls:
                x2, a2 = float(obs_log[k + 1][i, 0]), int(act_log[k + 1][i])
                ref[(k, i)] = GAMMA * phi_scalar(x2, a2) - phi_scalar(x, a)
    return ref


def _run_vector(envs, policy, n_calls, seed):
    rng = np.random.default_rng(seed)
    obs, _ = envs.reset(seed=seed)
    got: dict[tuple[int, int], float] = {}
    obs_log, act_log, term_log, trunc_log, final_log = [], [], [], [], []
    for k in range(n_calls):
        actions = rng.integers(0, 2, size=envs.num_envs)
        obs_log.append(np.array(obs))
        act_log.append(actions)
        obs, _, term, trunc, info = envs.step(actions)
        term_log.append(np.array(term))
        trunc_log.append(np.array(trunc))
        final = np.array(obs)
        if "final_obs" in info:
            for i in np.flatnonzero(info["_final_obs"]):
                final[i] = info["final_obs"][i]
        final_log.append(final)
        if INFO_ADVICE in info:
            for i in np.flatnonzero(info["_" + INFO_ADVICE]):
                assert (k - 1, int(i)) not in got
                got[(k - 1, int(i))] = float(info[INFO_ADVICE][i])
        if INFO_ADVICE_FINAL in info:
            for i in np.flatnonzero(info["_" + INFO_ADVICE_FINAL]):
                assert (k, int(i)) not in got
                got[(k, int(i))] = float(info[INFO_ADVICE_FINAL][i])
    return got, (obs_log, act_log, term_log, trunc_log, final_log)


def _always_one(obs):
    return np.ones(len(obs), dtype=np.int64)


@pytest.mark.parametrize("num_envs", [1, 3])
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_vector_matches_reference(num_envs, mode, seed):
    envs = VectorAdviceEnv(
        SyncVectorEnv([make(4)] * num_envs, autoreset_mode=mode), ADVICE, policy=_always_one
    )
    got, logs = _run_vector(envs, _always_one, 40, seed)
    ref = _reference(*logs, _always_one, mode)
    n_term = int(np.sum(logs[2]))
    n_trunc = int(np.sum(logs[3]))
    assert n_term > 0 and n_trunc > 0  # both boundaries are exercised
    # every transition but the run's last open ones has exactly its reference value
    assert set(got) == set(ref)
    for key, value in ref.items():
        assert got[key] == pytest.approx(value, abs=1e-12), key


def test_vector_next_step_by_hand():
    """Two sub-envs, time limit 2: both truncate, closed on the reset step by the agent's action."""
    envs = VectorAdviceEnv(SyncVectorEnv([make(2)] * 2), ADVICE)
    envs.reset()
    _, _, _, _, info = envs.step(np.array([0, 1]))  # Φ: env0 Φ(0,0)=0, env1 Φ(0,1)=1
    assert INFO_ADVICE not in info
    _, _, term, trunc, info = envs.step(np.array([1, 1]))  # env0 Φ(0,1)=1; env1 Φ(1,1)=1.5
    assert trunc.tolist() == [True, True] and not term.any()
    assert info["_" + INFO_ADVICE].tolist() == [True, True]
    assert info[INFO_ADVICE].tolist() == pytest.approx([0.9 * 1 - 0, 0.9 * 1.5 - 1])
    assert INFO_ADVICE_PENDING not in info  # NEXT_STEP closes it on the reset step
    # reset step: actions chosen at the final obs (env0 x=1, env1 x=2) close the episodes
    obs, _, _, _, info = envs.step(np.array([0, 1]))
    assert obs[:, 0].tolist() == [0.0, 0.0]  # the reset observations
    assert info[INFO_ADVICE].tolist() == pytest.approx([0.9 * 0.5 - 1, 0.9 * 2.0 - 1.5])
    assert INFO_ADVICE_FINAL not in info
    # the next call is the first real step of the new episodes: nothing to close yet
    _, _, _, _, info = envs.step(np.array([0, 0]))
    assert INFO_ADVICE not in info


def test_vector_same_step_pending_without_policy():
    envs = VectorAdviceEnv(
        SyncVectorEnv([make(2)] * 2, autoreset_mode=AutoresetMode.SAME_STEP), ADVICE
    )
    envs.reset()
    envs.step(np.array([0, 1]))
    obs, _, _, trunc, info = envs.step(np.array([1, 1]))
    assert trunc.all() and obs[:, 0].tolist() == [0.0, 0.0]
    assert info[INFO_ADVICE_PENDING].tolist() == [1.0, 1.5]
    assert INFO_ADVICE_FINAL not in info
    _, _, _, _, info = envs.step(np.array([1, 1]))
    assert INFO_ADVICE not in info  # new episodes: the open transition is not closed by a reset obs


def test_bad_arguments():
    with pytest.raises(InvalidParameterError, match="LookAheadAdvice"):
        AdviceEnv(make()(), rl.PotentialShaping(lambda o: o[:, 0], gamma=0.9))
    with pytest.raises(InvalidParameterError, match="policy"):
        VectorAdviceEnv(SyncVectorEnv([make()]), ADVICE, policy=3)
    with pytest.raises(EnvInterfaceError, match="reset"):
        VectorAdviceEnv(SyncVectorEnv([make()]), ADVICE).step(np.array([0]))


def test_vector_disabled_mode_truncation_uses_policy_at_returned_obs():
    envs = VectorAdviceEnv(
        SyncVectorEnv([make(2)] * 2, autoreset_mode=AutoresetMode.DISABLED),
        ADVICE,
        policy=_always_one,
    )
    envs.reset()
    envs.step(np.array([1, 0]))  # env0 Φ(0,1)=1; env1 Φ(0,0)=0
    obs, _, term, trunc, info = envs.step(np.array([1, 1]))  # env0 Φ(1,1)=1.5; env1 Φ(0,1)=1
    assert trunc.all() and not term.any()
    assert obs[:, 0].tolist() == [2.0, 1.0]  # no autoreset: the final obs
    assert info[INFO_ADVICE].tolist() == pytest.approx([0.9 * 1.5 - 1, 0.9 * 1 - 0])
    # F = 0.9·Φ(s_T, π(s_T) = 1) − Φ(s_t, a_t): env0 0.9·2 − 1.5, env1 0.9·1.5 − 1
    assert info[INFO_ADVICE_FINAL].tolist() == pytest.approx([0.3, 0.35])
    envs.reset(options={"reset_mask": np.array([True, True])})
    _, _, _, _, info = envs.step(np.array([0, 0]))
    assert INFO_ADVICE not in info
