"""A validation study: env, reward variants, trainer, seeds, budget, evaluation, true metric.

A study is written in Python (:class:`Study`) or in a TOML file (:func:`load_study`)::

    name = "frozenlake-shaping"
    gamma = 0.99
    seeds = 16                      # a count (0..15) or a list of seeds
    budget = 100000                 # env steps per run
    baseline = "sparse"

    [env]
    id = "FrozenLake-v1"            # or factory = "package.module:make_env"
    kwargs = { map_name = "8x8", is_slippery = true }

    [trainer]
    name = "tabular_q"              # or "sb3", or "package.module:my_trainer"
    learning_rate = 0.1             # every other key is a hyperparameter of the trainer

    [evaluation]
    every = 10000
    episodes = 100
    deterministic = true

    [true_metric]
    kind = "env_reward"             # or "success" with one real signal: info_key = "is_success",
                                    # threshold = 0.7 (env return >= 0.7) or fn = "mod:predicate";
                                    # or "custom" with fn = "package.module:function"

    [variants.sparse]
    reward = { terms = { task = { type = "env_reward" } } }   # inline, a file, or "module:attr"

    [variants.shaped]
    reward = "shaped_reward.toml"
    clip = [-1.0, 1.0]              # optional; normalize = { type = "return_scaling" } too

    [env_variants.other_map]        # evaluated at the end only (generalization)
    id = "FrozenLake-v1"
    kwargs = { map_name = "8x8", is_slippery = true, desc = ["SFFF…"] }

``module:attr`` references are resolved with the study file's directory searched first (for the
study's own imports only), so a study can sit next to the Python file that defines its potentials.
Every error names the file and the key path. A study's size is bounded before anything is
allocated (:data:`LIMITS`): at most 10,000 seeds, 100,000 runs, 10⁹ env steps per run, 10,000
evaluation points per run and 100,000 episodes per evaluation.

Example:
    >>> study = Study(env="FrozenLake-v1", env_kwargs={"is_slippery": False},
    ...               variants={"sparse": {"terms": {"task": {"type": "env_reward"}}}},
    ...               seeds=2, budget=1000, evaluation={"every": 500, "episodes": 5})
    >>> [(t.variant.name, t.seed) for t in study.tasks()]
    [('sparse', 0), ('sparse', 1)]
"""

from __future__ import annotations

import hashlib
import json
import re
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from rewardlab.checks import check_gamma
from rewardlab.errors import ConfigError, RewardlabError
from rewardlab.jsonable import to_jsonable
from rewardlab.reward import Reward
from rewardlab.study.envspec import EnvSpec, RunTask, VariantSpec
from rewardlab.study.types import EvalSchedule, TrueMetric

__all__ = ["LIMITS", "Study", "load_study", "module_source", "study_from_dict"]

#: The largest study rewardlab accepts, checked before anything is allocated.
LIMITS = {
    "seeds": 10_000,  # seeds per variant (a count or a list)
    "runs": 100_000,  # variants x seeds
    "budget": 10**9,  # env steps per run
    "evaluation_points": 10_000,  # ceil(budget / evaluation.every)
    "evaluation_episodes": 100_000,  # episodes per evaluation
    "seed_value": 2**63 - 1,  # largest seed
}

_TOP_KEYS = {
    "name",
    "gamma",
    "seeds",
    "budget",
    "baseline",
    "env",
    "trainer",
    "evaluation",
    "true_metric",
    "variants",
    "env_variants",
    "verify",
    "reference",
}


class Study:
    """A validation study (see the module docstring for the TOML form).

    Args:
        env: a Gymnasium id, an :class:`EnvSpec`, or ``{"id"|"factory": …, "kwargs": …}``.
        variants: ``{name: reward}`` where a reward is an ``rl.Reward``, a reward spec dict, a
            reward file path, ``"module:attr"``, or ``{"reward": …, "normalize": …, "clip": …}``
            (or a :class:`VariantSpec`).
        baseline: the variant others are compared with (default: the first).
        trainer: ``"tabular_q"``, ``"sb3"`` or ``"module:attr"``.
        hyperparams: the trainer's hyperparameters.
        seeds: a count ``n`` (seeds ``0…n−1``) or a list of distinct seeds.
        budget: env steps per run.
        evaluation: ``{"every": steps, "episodes": m, "deterministic": True}`` or an
            :class:`EvalSchedule` (default: 10 evaluations of 50 episodes).
        true_metric: ``"success"``, ``"env_reward"``, ``"module:attr"``, a dict, or a
            :class:`TrueMetric`.
        env_variants: ``{name: env}`` shifted envs for the generalization gap.
        gamma: the learner's discount (shaping and normalization are linted against it).
        name: the study's name.
        env_kwargs: keyword arguments when ``env`` is an id.
        verify: compute the exact invariance verdict of each variant against the baseline when
            the env is tabular.
        reference: the ``[reference]`` table (``rl.bottleneck`` per variant): ``{"variant": …}``,
            ``{"policy": "module:attr"}`` or ``{"demonstrations": "file.npz"}``, with ``paired``
            and ``min_effect`` (:mod:`rewardlab.study.reference`).
        base_dir: directory for relative reward files, searched first for ``module:attr``
            references while the study is built and run (here and in workers, for those calls
            only: :func:`rewardlab.config.import_path`; ``sys.path`` is never left changed).
    """

    def __init__(
        self,
        env: Any,
        variants: Mapping[str, Any],
        *,
        baseline: str | None = None,
        trainer: str = "tabular_q",
        hyperparams: Mapping[str, Any] | None = None,
        seeds: int | Sequence[int] = 8,
        budget: int = 100_000,
        evaluation: Any = None,
        true_metric: Any = "success",
        env_variants: Mapping[str, Any] | None = None,
        gamma: float = 0.99,
        name: str = "study",
        env_kwargs: Mapping[str, Any] | None = None,
        verify: bool = True,
        base_dir: str | Path | None = None,
        source: str = "Study",
        reference: Any = None,
    ) -> None:
        self.source = source
        self.base_dir = None if base_dir is None else str(Path(base_dir).resolve())
        self.name = _str(name, "name", source)
        self.gamma = _wrap(lambda: check_gamma(gamma, "study gamma"), source, "gamma")
        self.env = _here(_env(env, env_kwargs, source, "env"), self.base_dir)
        if not isinstance(variants, Mapping) or not variants:
            raise ConfigError(f"{source}: variants: expected a non-empty table of reward variants.")
        self.variants = tuple(
            _variant(k, v, source, f"variants.{k}", self.base_dir) for k, v in variants.items()
        )
        names = [v.name for v in self.variants]
        self.baseline = names[0] if baseline is None else _str(baseline, "baseline", source)
        if self.baseline not in names:
            raise ConfigError(
                f"{source}: baseline: {self.baseline!r} is not a variant; the variants are {names}."
            )
        self.trainer = _str(trainer, "trainer.name", source)
        self.hyperparams = dict(hyperparams or {})
        self.seeds = _seeds(seeds, source)
        if len(self.variants) * len(self.seeds) > LIMITS["runs"]:
            raise ConfigError(
                f"{source}: seeds: {len(self.variants)} variants x {len(self.seeds)} seeds = "
                f"{len(self.variants) * len(self.seeds)} runs, more than the limit of "
                f"{LIMITS['runs']}; use fewer seeds or variants."
            )
        if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
            raise ConfigError(
                f"{source}: budget: expected a positive number of env steps, got {budget!r}."
            )
        if budget > LIMITS["budget"]:
            raise ConfigError(
                f"{source}: budget: {budget} env steps per run is more than the limit of "
                f"{LIMITS['budget']:.0e}; use a smaller budget."
            )
        self.budget = budget
        self.schedule = _schedule(evaluation, budget, source)
        self.true_metric = _metric(true_metric, source)
        self.env_variants = {
            _str(k, f"env_variants.{k}", source): _here(
                _env(v, None, source, f"env_variants.{k}"), self.base_dir
            )
            for k, v in (env_variants or {}).items()
        }
        if "train" in self.env_variants:
            raise ConfigError(
                f"{source}: env_variants.train: the name 'train' is reserved for "
                "the training env; rename it."
            )
        if not isinstance(verify, bool):
            raise ConfigError(
                f"{source}: verify: expected true or false, got {verify!r} "
                f"({type(verify).__name__}); write verify = false (no quotes) to skip it."
            )
        self.verify = verify
        from rewardlab.study.reference import reference_from_dict

        self.reference = reference_from_dict(
            reference, source, [v.name for v in self.variants], self.base_dir
        )

    # ------------------------------------------------------------------------------------------
    def tasks(self) -> list[RunTask]:
        """Every run of the study, variant-major, in seed order."""
        return [
            RunTask(
                variant=v,
                seed=s,
                env=self.env,
                env_variants=self.env_variants,
                budget=self.budget,
                schedule=self.schedule,
                true_metric=self.true_metric,
                gamma=self.gamma,
                trainer=self.trainer,
                hyperparams=self.hyperparams,
            )
            for v in self.variants
            for s in self.seeds
        ]

    def variant(self, name: str) -> VariantSpec:
        """The variant named ``name``."""
        for v in self.variants:
            if v.name == name:
                return v
        raise ConfigError(
            f"no variant named {name!r}; the variants are {[v.name for v in self.variants]}."
        )

    def to_dict(self) -> dict[str, Any]:
        """A canonical, JSON-serializable description (rewards given as objects by repr)."""
        out = {
            "name": self.name,
            "gamma": self.gamma,
            "env": self.env.to_dict(),
            "variants": {
                v.name: {
                    "reward": to_jsonable(v.reward),
                    "normalize": v.normalize,
                    "clip": None if v.clip is None else list(v.clip),
                }
                for v in self.variants
            },
            "baseline": self.baseline,
            "trainer": self.trainer,
            "hyperparams": to_jsonable(self.hyperparams),
            "seeds": list(self.seeds),
            "budget": self.budget,
            "evaluation": {
                "every": self.schedule.every,
                "episodes": self.schedule.episodes,
                "deterministic": self.schedule.deterministic,
            },
            "true_metric": self.true_metric.to_dict(),
            "env_variants": {k: e.to_dict() for k, e in self.env_variants.items()},
            "verify": self.verify,
        }
        if self.reference is not None:  # absent otherwise: older stores keep their spec hash
            out["reference"] = self.reference.to_dict()
        return out

    def spec_hash(self) -> str:
        """SHA-256 of the study's content: a store refuses to resume a different study.

        It covers :meth:`to_dict` (sorted keys) and what that names but does not contain: the
        bytes of every file a string in it names (reward files, ``.npy`` tables, relative to
        ``base_dir``), the source file of every ``"module:attr"`` reference (found by path with
        :func:`module_source`: hashing never imports or runs anything), and, for rewards
        given as Python objects, a digest of their cloudpickle (code and arrays included). The
        references made inside TOML reward files are followed the same way.
        """
        content = _fingerprint(self.to_dict(), self.base_dir)
        content["reward_objects"] = {
            v.name: hashlib.sha256(_pickled(v.reward)).hexdigest()
            for v in self.variants
            if isinstance(v.reward, Reward)
        }
        blob = json.dumps(content, sort_keys=True, default=str).encode()
        return hashlib.sha256(blob).hexdigest()

    def __repr__(self) -> str:
        return (
            f"Study({self.name!r}, env={self.env.label}, variants={[v.name for v in self.variants]}"
            f", seeds={len(self.seeds)}, budget={self.budget}, trainer={self.trainer!r})"
        )


def load_study(path: str | Path) -> Study:
    """Load a study from a TOML file (see the module docstring)."""
    from rewardlab.files import parse_toml, read_text_file

    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: no such study file.")
    data = parse_toml(read_text_file(p, "study file"), str(p))
    return study_from_dict(data, source=str(p), base_dir=p.parent)


def study_from_dict(
    data: Mapping[str, Any], source: str = "<study>", base_dir: str | Path | None = None
) -> Study:
    """Build a :class:`Study` from a parsed TOML table."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: expected a table, got {data!r}.")
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise ConfigError(
            f"{source}: unknown top-level key(s) {unknown}; allowed: {sorted(_TOP_KEYS)}."
        )
    for key in ("env", "variants"):
        if key not in data:
            raise ConfigError(f"{source}: missing required key {key!r}.")
    trainer = data.get("trainer", {"name": "tabular_q"})
    if isinstance(trainer, str):
        trainer = {"name": trainer}
    if not isinstance(trainer, Mapping):
        raise ConfigError(f"{source}: trainer: expected a table with 'name', got {trainer!r}.")
    trainer = dict(trainer)
    trainer_name = trainer.pop("name", "tabular_q")
    return Study(
        env=data["env"],
        variants=data["variants"],
        baseline=data.get("baseline"),
        trainer=trainer_name,
        hyperparams=trainer,
        seeds=data.get("seeds", 8),
        budget=data.get("budget", 100_000),
        evaluation=data.get("evaluation"),
        true_metric=data.get("true_metric", "success"),
        env_variants=data.get("env_variants"),
        gamma=data.get("gamma", 0.99),
        name=data.get("name", Path(source).stem if source != "<study>" else "study"),
        verify=data.get("verify", True),
        base_dir=base_dir,
        source=source,
        reference=data.get("reference"),
    )


# -- parsing helpers ------------------------------------------------------------------------------
def _wrap(fn: Any, source: str, path: str) -> Any:
    try:
        return fn()
    except RewardlabError as exc:
        if isinstance(exc, ConfigError):
            raise
        text = str(exc)
        if text.startswith(f"{path}: "):  # the check already named the key path: name it once
            text = text[len(path) + 2 :]
        raise ConfigError(f"{source}: {path}: {text}") from exc


def _str(value: Any, path: str, source: str) -> str:
    if not isinstance(value, str) or not value:
        raise ConfigError(f"{source}: {path}: expected a non-empty string, got {value!r}.")
    return value


def _here(env: EnvSpec, base_dir: str | None) -> EnvSpec:
    """``env`` with its factory resolved next to the study file (unless it names its own dir)."""
    if base_dir is None or env.base_dir is not None or env.factory is None:
        return env
    import dataclasses

    return dataclasses.replace(env, base_dir=base_dir)


def _env(value: Any, kwargs: Mapping[str, Any] | None, source: str, path: str) -> EnvSpec:
    if isinstance(value, EnvSpec):
        return value
    if isinstance(value, str):
        if ":" in value:
            return EnvSpec(factory=value, kwargs=dict(kwargs or {}))
        return EnvSpec(id=value, kwargs=dict(kwargs or {}))
    if isinstance(value, Mapping):
        allowed = {"id", "factory", "kwargs", "max_episode_steps"}
        unknown = sorted(set(value) - allowed)
        if unknown:
            raise ConfigError(
                f"{source}: {path}: unknown key(s) {unknown}; allowed: {sorted(allowed)}."
            )
        kw = value.get("kwargs", {})
        if not isinstance(kw, Mapping):
            raise ConfigError(f"{source}: {path}.kwargs: expected a table, got {kw!r}.")
        mes = value.get("max_episode_steps")
        if mes is not None and (isinstance(mes, bool) or not isinstance(mes, int) or mes < 1):
            raise ConfigError(
                f"{source}: {path}.max_episode_steps: expected a positive int, got {mes!r}."
            )
        return _wrap(
            lambda: EnvSpec(
                id=value.get("id"),
                factory=value.get("factory"),
                kwargs=dict(kw),
                max_episode_steps=mes,
            ),
            source,
            path,
        )
    raise ConfigError(
        f"{source}: {path}: expected a Gymnasium id, 'module:factory' or a table "
        f"with id/factory and kwargs, got {value!r}."
    )


def _variant(name: Any, value: Any, source: str, path: str, base_dir: str | None) -> VariantSpec:
    _str(name, path, source)
    if isinstance(value, VariantSpec):
        return value
    if isinstance(value, Mapping) and "reward" in value:
        allowed = {"reward", "normalize", "clip"}
        unknown = sorted(set(value) - allowed)
        if unknown:
            raise ConfigError(
                f"{source}: {path}: unknown key(s) {unknown}; allowed: {sorted(allowed)}."
            )
        reward, normalize, clip = value["reward"], value.get("normalize"), value.get("clip")
    else:
        reward, normalize, clip = value, None, None
    if normalize is not None and not isinstance(normalize, Mapping):
        raise ConfigError(
            f"{source}: {path}.normalize: expected a table such as "
            f"{{type = 'return_scaling', gamma = 0.99}}, got {normalize!r}."
        )
    if clip is not None:
        from rewardlab.checks import check_bounds

        clip = _wrap(lambda: check_bounds(clip, f"{path}.clip"), source, f"{path}.clip")
    spec = VariantSpec(
        name=name,
        reward=reward,
        normalize=None if normalize is None else dict(normalize),
        clip=clip,
        base_dir=base_dir,
    )
    try:  # fail at load time, not in a worker halfway through the study
        spec.build_reward()
        spec.build_normalizer()
    except RewardlabError as exc:
        raise ConfigError(f"{source}: {path}: {exc}") from exc
    return spec


def _seeds(value: Any, source: str) -> tuple[int, ...]:
    limit = LIMITS["seeds"]
    if isinstance(value, int) and not isinstance(value, bool):
        if value < 1:
            raise ConfigError(f"{source}: seeds: expected a positive count, got {value!r}.")
        if value > limit:
            raise ConfigError(
                f"{source}: seeds: {value} seeds is more than the limit of {limit}; a study "
                "needs tens of seeds, not millions."
            )
        return tuple(range(value))
    if isinstance(value, Sequence) and not isinstance(value, str) and value:
        if len(value) > limit:
            raise ConfigError(
                f"{source}: seeds: {len(value)} seeds is more than the limit of {limit}."
            )
        top = LIMITS["seed_value"]
        if not all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s <= top for s in value):
            raise ConfigError(
                f"{source}: seeds: expected ints in [0, 2**63 - 1], got {_short(value)}."
            )
        if len(set(value)) != len(value):
            raise ConfigError(f"{source}: seeds: duplicate seeds in {list(value)}.")
        return tuple(int(s) for s in value)
    raise ConfigError(f"{source}: seeds: expected a count or a list of seeds, got {_short(value)}.")


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 200 else text[:200] + "…"


def _schedule(value: Any, budget: int, source: str) -> EvalSchedule:
    if isinstance(value, EvalSchedule):
        return value
    if value is None:
        return EvalSchedule(every=max(1, budget // 10), episodes=50)
    if not isinstance(value, Mapping):
        raise ConfigError(
            f"{source}: evaluation: expected a table with every/episodes, got {value!r}."
        )
    unknown = sorted(set(value) - {"every", "episodes", "deterministic"})
    if unknown:
        raise ConfigError(
            f"{source}: evaluation: unknown key(s) {unknown}; allowed: "
            "['deterministic', 'episodes', 'every']."
        )
    det = value.get("deterministic", True)
    if not isinstance(det, bool):
        raise ConfigError(
            f"{source}: evaluation.deterministic: expected true or false, got {det!r}."
        )
    schedule: EvalSchedule = _wrap(
        lambda: EvalSchedule(
            every=value.get("every", max(1, budget // 10)),
            episodes=value.get("episodes", 50),
            deterministic=det,
        ),
        source,
        "evaluation",
    )
    n_points = -(-budget // schedule.every)
    if n_points > LIMITS["evaluation_points"]:
        raise ConfigError(
            f"{source}: evaluation.every: {schedule.every} gives {n_points} evaluation points per "
            f"run, more than the limit of {LIMITS['evaluation_points']}; evaluate less often."
        )
    if schedule.episodes > LIMITS["evaluation_episodes"]:
        raise ConfigError(
            f"{source}: evaluation.episodes: {schedule.episodes} is more than the limit of "
            f"{LIMITS['evaluation_episodes']}."
        )
    return schedule


def _metric(value: Any, source: str) -> TrueMetric:
    if isinstance(value, TrueMetric):
        return value
    if isinstance(value, str):
        if ":" in value:
            return TrueMetric("custom", fn=value)
        return _wrap(lambda: TrueMetric(value), source, "true_metric")
    if isinstance(value, Mapping):
        allowed = {"kind", "info_key", "fn", "rate", "threshold"}
        unknown = sorted(set(value) - allowed)
        if unknown:
            raise ConfigError(
                f"{source}: true_metric: unknown key(s) {unknown}; allowed: {sorted(allowed)}."
            )
        rate = value.get("rate")
        if rate is not None and not isinstance(rate, bool):
            raise ConfigError(f"{source}: true_metric.rate: expected true or false, got {rate!r}.")
        return _wrap(
            lambda: TrueMetric(
                value.get("kind", "success"),
                info_key=value.get("info_key"),
                fn=value.get("fn"),
                rate=rate,
                threshold=value.get("threshold"),
            ),
            source,
            "true_metric",
        )
    raise ConfigError(
        f"{source}: true_metric: expected 'success', 'env_reward', "
        f"'module:attr' or a table, got {value!r}."
    )


def _pickled(obj: Any) -> bytes:
    import cloudpickle

    return bytes(cloudpickle.dumps(obj))


def _file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _fingerprint(x: Any, base_dir: str | None) -> Any:
    """``x`` with every string that names a file or a module replaced by its content's digest."""
    if isinstance(x, Mapping):
        return {str(k): _fingerprint(v, base_dir) for k, v in x.items()}
    if isinstance(x, list):
        return [_fingerprint(v, base_dir) for v in x]
    if not isinstance(x, str):
        return x
    if _REF.match(x):
        origin = module_source(x.split(":", 1)[0], base_dir)
        if origin is not None:
            return {"ref": x, "source_sha256": _file_digest(origin)}
        return x
    path = Path(x)
    if not path.is_absolute() and base_dir is not None:
        path = Path(base_dir) / path
    if len(x) < 4096 and path.suffix and path.is_file():
        out: dict[str, Any] = {"file": x, "sha256": _file_digest(path)}
        if path.suffix == ".toml":  # a reward file: follow the references it makes too
            import tomllib

            try:
                out["refs"] = _fingerprint(tomllib.loads(path.read_text()), str(path.parent))
            except (tomllib.TOMLDecodeError, UnicodeDecodeError):
                pass  # not a reward file; its bytes are hashed all the same
        return out
    return x


_REF = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")


def module_source(module: str, base_dir: str | None = None) -> Path | None:
    """The source file of ``module``, found by path, without importing or running anything.

    Each dotted part is looked up with :class:`importlib.machinery.PathFinder` — the finder that
    only reads directories — starting from ``base_dir`` and ``sys.path``, then inside the package
    found so far (``importlib.util.find_spec`` would import the parent packages of a dotted name,
    running their ``__init__``). None for a module with no source file (built-in, frozen,
    extension, namespace package) or none found.

    Example:
        >>> module_source("rewardlab.study.spec").name
        'spec.py'
    """
    from importlib.machinery import PathFinder

    parts = module.split(".")
    search: list[str] = ([base_dir] if base_dir else []) + [p for p in sys.path if p]
    found = None
    for i in range(len(parts)):
        try:
            found = PathFinder.find_spec(".".join(parts[: i + 1]), search)
        except (ImportError, ValueError, OSError):
            return None
        if found is None:
            return None
        if i < len(parts) - 1:
            locations = found.submodule_search_locations
            if not locations:
                return None
            search = list(locations)
    origin = getattr(found, "origin", None)
    if origin and origin.endswith(".py") and Path(origin).is_file():
        return Path(origin)
    return None
