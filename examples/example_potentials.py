"""Potentials of the example studies (importable: a study puts its folder on sys.path)."""

import numpy as np


def frozenlake4_potential(obs):
    """FrozenLake 4x4: Φ(s) = 0.99 ** (Manhattan distance to the goal at row 3, column 3)."""
    s = np.asarray(obs)
    return np.power(0.99, np.abs(s // 4 - 3) + np.abs(s % 4 - 3)).astype(float)


def mountaincar_energy(obs):
    """MountainCar: mechanical energy, Φ(s) = 100 · (0.5·v²/0.07² · 0.0025 + g·h(x))-style.

    Height h(x) = 0.45·sin(3x) + 0.55 (the track of MountainCar-v0), speed v; the constants
    put kinetic and potential energy on comparable scales. A car that swings higher has more
    energy, so this potential rewards the swing that sparse rewards never reveal.
    """
    x, v = obs[..., 0], obs[..., 1]
    height = 0.45 * np.sin(3.0 * x) + 0.55
    return 100.0 * (0.0025 * height + 0.5 * v * v)


def mountaincar_reached_flag(episode):
    """MountainCar-v0's success predicate: the episode *terminated*.

    This is a statement about this env, not a rule: MountainCar-v0 terminates only when the car
    reaches the flag (position >= 0.5), and its 200-step time limit *truncates*. It reports no
    ``info["is_success"]``, and its registered reward_threshold (-110) asks for more than
    reaching the flag, so the study names this predicate as its success signal.
    """
    return bool(episode.terminated)


def cartpole_upright(obs):
    """CartPole: Φ(s) = −|θ| / 0.2095 − |x| / 2.4, the pole angle and cart position as fractions
    of the limits where the episode terminates (0 when upright and centred, −1 at a limit)."""
    return -np.abs(obs[..., 2]) / 0.2095 - np.abs(obs[..., 0]) / 2.4
