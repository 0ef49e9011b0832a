"""rewardlab's own error and warning types.

Every error raised by rewardlab names the value it received, where it came from (a term name, an env
index, a step, a config file and key path) and what to do about it.

Example:
    >>> from rewardlab.errors import RewardlabError, ConfigError
    >>> issubclass(ConfigError, RewardlabError) and issubclass(ConfigError, ValueError)
    True
"""

from __future__ import annotations


class RewardlabError(Exception):
    """Base class of every error rewardlab raises on purpose."""


class InvalidParameterError(RewardlabError, ValueError):
    """A constructor argument is out of its domain (γ outside [0, 1], ε ≤ 0, low ≥ high, ...)."""


class UnknownTermError(RewardlabError, KeyError):
    """A name (in ``weights``, a config file, a lookup) does not match any reward term."""

    def __str__(self) -> str:  # KeyError quotes its message; keep it readable
        return str(self.args[0]) if self.args else ""


class NonFiniteRewardError(RewardlabError, FloatingPointError):
    """A term, potential or normalizer produced NaN or ±inf."""


class TermShapeError(RewardlabError, ValueError):
    """A term or potential returned an array of the wrong shape."""


class ConfigError(RewardlabError, ValueError):
    """A reward or study file is malformed; the message names the file and key path."""


class EnvInterfaceError(RewardlabError, TypeError):
    """The environment does not offer what a wrapper or term needs."""


class MissingExtraError(RewardlabError, ImportError):
    """An optional dependency is not installed; the message names the extra to install."""


class RewardlabWarning(UserWarning):
    """Base class of rewardlab's warnings."""


class LintWarning(RewardlabWarning):
    """Issued by :func:`rewardlab.wrap` when the linter finds a problem in a reward pipeline."""


class NonFiniteRewardWarning(RewardlabWarning):
    """Issued instead of :class:`NonFiniteRewardError` when ``on_nonfinite="warn"``."""


def require_extra(module: str, extra: str, what: str) -> object:
    """Import ``module`` or raise :class:`MissingExtraError` naming the extra to install.

    Args:
        module: the module to import, e.g. ``"stable_baselines3"``.
        extra: the rewardlab extra that provides it, e.g. ``"sb3"``.
        what: the feature that needs it, for the message.
    """
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingExtraError(
            f"{what} needs the optional dependency {module!r}, which is not installed. "
            f"Install it with: pip install 'rewardlab[{extra}]'"
        ) from exc


class ConvergenceError(RewardlabError, ArithmeticError):
    """An iterative solver (value iteration, policy evaluation) did not meet its stopping rule."""


class WorkerCrashError(RewardlabError, RuntimeError):
    """A worker process died (crash, out of memory, or a script without a ``__main__`` guard)."""


class TermEvaluationError(RewardlabError, RuntimeError):
    """A reward term (or its potential) raised while it was evaluated.

    The message names the term, the env index (or the batch of envs, for a batched evaluation)
    and the episode step; the original exception is chained (``raise ... from err``) and shown
    below it in the traceback.
    """
