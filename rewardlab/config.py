"""Rewards written as TOML or YAML files.

A file names terms, their weights and parameters::

    # reward.toml
    on_nonfinite = "raise"            # optional: raise | warn | zero

    [terms.task]
    type = "env_reward"

    [terms.progress]
    type = "potential_shaping"
    weight = 10.0
    gamma = 0.99
    potential = { type = "negative_distance", position = 0, goal = [0.45] }

    [terms.effort]
    type = "action_cost"
    scale = 0.1

    [terms.mine]
    type = "my_package.rewards:energy_term"   # user code (see below)

User code referenced by ``type = "module:attr"`` may be a Term class (constructed with the other
keys), a factory function (called with them), a Term instance, or a term function
``f(transition) -> (N,)`` (no other keys).

``type`` is a built-in name (``env_reward``, ``success_bonus``, ``potential_shaping``,
``action_cost``, ``action_smoothness``, ``safety_penalty``, ``region_penalty``,
``forward_progress``, ``alive_bonus``, ``table_reward``, ``progress_bonus``) or ``"module:attr"``.
The other keys are the constructor's arguments; function-valued arguments (``position``,
``distance``, ``healthy``…) may be ``"module:attr"`` strings or, for extractors, observation
indices. ``potential`` is a ``"module:attr"`` string or a table with its own ``type``
(``negative_distance``, ``table``, ``time``, or ``"module:attr"``). A ``table``/``values`` given
as a ``.npy`` path is loaded (``allow_pickle=False``) relative to the file. Weights go in each
term's ``weight`` key or in a top-level ``[weights]`` table, not both.

Every error names the file, the key path and what was expected.

Example:
    >>> spec = {"terms": {"task": {"type": "env_reward"},
    ...                   "effort": {"type": "action_cost", "scale": 0.1, "weight": 2.0}}}
    >>> reward_from_dict(spec).weights
    {'task': 1.0, 'effort': 2.0}
"""

from __future__ import annotations

import importlib
import inspect
import math
import re
import sys
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from rewardlab.errors import ConfigError, RewardlabError
from rewardlab.files import (
    key_path,
    load_npy,
    one_line,
    parse_toml,
    parse_yaml,
    read_text_file,
    show_value,
)
from rewardlab.reward import Reward
from rewardlab.shaping.potential_shaping import PotentialShaping
from rewardlab.shaping.potentials import (
    NegativeDistance,
    Potential,
    StatePotential,
    TablePotential,
    TimePotential,
)
from rewardlab.terms import (
    ActionCost,
    ActionSmoothness,
    AliveBonus,
    EnvReward,
    ForwardProgress,
    FunctionTerm,
    ProgressBonus,
    RegionPenalty,
    SafetyPenalty,
    SuccessBonus,
    TableReward,
    Term,
)

__all__ = ["TERM_TYPES", "import_path", "load_reward", "resolve_ref", "reward_from_dict"]

TERM_TYPES: dict[str, type[Term]] = {
    "env_reward": EnvReward,
    "success_bonus": SuccessBonus,
    "potential_shaping": PotentialShaping,
    "action_cost": ActionCost,
    "action_smoothness": ActionSmoothness,
    "safety_penalty": SafetyPenalty,
    "region_penalty": RegionPenalty,
    "forward_progress": ForwardProgress,
    "alive_bonus": AliveBonus,
    "table_reward": TableReward,
    "progress_bonus": ProgressBonus,
}
_POTENTIAL_TYPES: dict[str, type[Potential]] = {
    "negative_distance": NegativeDistance,
    "table": TablePotential,
    "time": TimePotential,
    "state": StatePotential,
}
_CALLABLE_PARAMS = {
    "position", "goal", "distance", "clearance", "healthy", "predicate", "index", "fn",
}  # fmt: skip
_ARRAY_FILE_PARAMS = {"table", "values"}
_REF = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")


def _show(value: Any) -> str:
    """:func:`rewardlab.files.show_value` at this module's message width (80 characters)."""
    return show_value(value, 80)


@contextmanager
def import_path(*dirs: str | Path | None) -> Iterator[None]:
    """Put ``dirs`` first on ``sys.path`` for the ``with`` block only, then restore it exactly.

    This is how rewardlab imports user modules named by ``"module:attr"`` next to a reward or
    study file: never by editing ``sys.path`` for good. ``None`` entries are ignored. A module
    imported inside the block stays imported (in ``sys.modules``) afterwards, as any import does.

    Example:
        >>> import sys
        >>> before = list(sys.path)
        >>> with import_path("/tmp/somewhere"):
        ...     sys.path[0]
        '/tmp/somewhere'
        >>> sys.path == before
        True
    """
    saved = list(sys.path)
    extra = [str(Path(d).resolve()) for d in dirs if d is not None]
    sys.path[:0] = [d for d in extra if d not in sys.path[: len(extra)]]
    try:
        yield
    finally:
        sys.path[:] = saved


def resolve_ref(ref: str, where: str = "", base_dir: str | Path | None = None) -> Any:
    """Import ``"package.module:attr"`` (``attr`` may be dotted) and return the object.

    ``base_dir`` (the directory of the reward or study file that names ``ref``) is searched
    first, for this import only (:func:`import_path`).

    Example:
        >>> resolve_ref("math:pi")
        3.141592653589793
    """
    if not isinstance(ref, str) or not _REF.match(ref):
        raise ConfigError(f"{where}expected a reference 'package.module:attr', got {ref!r}.")
    module_name, attr = ref.split(":", 1)
    try:
        with import_path(base_dir):
            obj: Any = importlib.import_module(module_name)
    except ImportError as exc:
        near = "" if base_dir is None else f" (searched {str(base_dir)!r} first)"
        raise ConfigError(
            f"{where}cannot import module {module_name!r} of {ref!r}{near}: {exc}. Is the "
            "package installed, or the module next to the file that names it?"
        ) from exc
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ConfigError(
                f"{where}module {module_name!r} has no attribute {attr!r} (from {ref!r})."
            ) from None
    return obj


def load_reward(path: str | Path) -> Reward:
    """Load an :class:`rl.Reward <rewardlab.Reward>` from a ``.toml``, ``.yaml`` or ``.yml`` file.

    YAML needs PyYAML (``pip install 'rewardlab[yaml]'``); TOML uses the standard library.
    The file is read through :mod:`rewardlab.files`: at most
    :data:`~rewardlab.files.MAX_TEXT_BYTES`, UTF-8, nested at most
    :data:`~rewardlab.files.MAX_NESTING_DEPTH` deep, at most
    :data:`~rewardlab.files.MAX_CONFIG_VALUES` values (YAML aliases counted expanded), no
    duplicate YAML keys.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".toml", ".yaml", ".yml"):
        raise ConfigError(f"{p}: unknown reward file type {suffix!r}; use .toml, .yaml or .yml.")
    text = read_text_file(p, "reward file")
    data = parse_toml(text, str(p)) if suffix == ".toml" else parse_yaml(text, str(p))
    return reward_from_dict(data, source=str(p), base_dir=p.parent)


def reward_from_dict(
    spec: Any, source: str = "<dict>", base_dir: str | Path | None = None
) -> Reward:
    """Build a :class:`~rewardlab.Reward` from a parsed spec (the format of :func:`load_reward`).

    Args:
        spec: the mapping (as parsed from TOML/YAML, or inline in a study file).
        source: named in error messages (a file path).
        base_dir: directory that relative ``.npy`` paths are resolved against.
    """
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    if not isinstance(spec, Mapping):
        raise ConfigError(f"{source}: expected a table with a 'terms' key, got {_show(spec)}.")
    unknown = set(spec) - {"terms", "weights", "on_nonfinite"}
    if unknown:
        raise ConfigError(
            f"{source}: unknown top-level key(s) {sorted(unknown)}; allowed: terms, weights, "
            "on_nonfinite."
        )
    terms_spec = spec.get("terms")
    if not isinstance(terms_spec, Mapping) or not terms_spec:
        raise ConfigError(
            f"{source}: key 'terms' must be a non-empty table of terms, e.g. "
            f'[terms.task] type = "env_reward"; got {_show(terms_spec)}.'
        )
    weights_spec = spec.get("weights", {})
    if not isinstance(weights_spec, Mapping):
        raise ConfigError(f"{source}: key 'weights' must be a table, got {_show(weights_spec)}.")
    terms: dict[str, Any] = {}
    weights: dict[str, float] = {}
    for name, tspec in terms_spec.items():
        path = key_path("terms", name)
        if not isinstance(name, str) or not name:
            raise ConfigError(
                f"{source}: {path}: a term name must be a non-empty string, got "
                f"{_show(name)}; write the name as a plain word, e.g. [terms.task]."
            )
        if not isinstance(tspec, Mapping):
            raise ConfigError(
                f"{source}: {path}: expected a table with a 'type' key, got {_show(tspec)}."
            )
        tspec = dict(tspec)
        if "weight" in tspec:
            if name in weights_spec:
                raise ConfigError(
                    f"{source}: {path}.weight and {key_path('weights', name)} are both given; "
                    "keep one."
                )
            weights[name] = _number(tspec.pop("weight"), f"{source}: {path}.weight")
        terms[name] = _build(tspec, source, path, base, TERM_TYPES, "term")
    for name, w in weights_spec.items():
        if name not in terms:
            raise ConfigError(
                f"{source}: {key_path('weights', name)}: no term named {_show(name)}; the terms "
                f"are {list(terms)}."
            )
        weights[name] = _number(w, f"{source}: {key_path('weights', name)}")
    try:
        return Reward(terms, weights, on_nonfinite=spec.get("on_nonfinite", "raise"))
    except RewardlabError as exc:
        raise ConfigError(f"{source}: {one_line(exc)}") from exc


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: expected a number, got {_show(value)}.")
    try:
        return float(value)
    except OverflowError:
        raise ConfigError(
            f"{where}: the number {_show(value)} is too large for a float; use a finite number."
        ) from None


def _numeric_list(value: list[Any], where: str) -> list[Any]:
    """Check that a list parameter is a non-empty rectangular array of finite numbers.

    Booleans are not numbers here (``true`` in a table is a typo); the nesting depth is already
    bounded by :data:`rewardlab.files.MAX_NESTING_DEPTH`, so the recursion is too.
    """

    def shape(v: Any, idx: str) -> tuple[int, ...]:
        if isinstance(v, list):
            if not v:
                raise ConfigError(
                    f"{where}{idx}: an empty list; expected a non-empty list of numbers."
                )
            shapes = [shape(x, f"{idx}[{i}]") for i, x in enumerate(v)]
            for i, sh in enumerate(shapes):
                if sh != shapes[0]:
                    raise ConfigError(
                        f"{where}: ragged array: {idx or ''}[0] has shape {shapes[0]} but "
                        f"{idx or ''}[{i}] has shape {sh}; every row must have the same length."
                    )
            return (len(v), *shapes[0])
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"{where}{idx}: expected a number, got {_show(v)}.")
        try:
            ok = math.isfinite(float(v))
        except OverflowError:
            ok = False
        if not ok:
            raise ConfigError(f"{where}{idx}: expected a finite number, got {_show(v)}.")
        return ()

    shape(value, "")
    return value


_NUMBER_TYPES = {"float", "int"}


def _check_annotated_types(factory: Any, kwargs: dict[str, Any], where: str) -> None:
    """Refuse a value whose type contradicts a built-in constructor's annotation.

    ``on_termination_only = "no"`` must not be read as true, nor ``scale = true`` as 1.
    """
    try:
        params = inspect.signature(factory).parameters
    except (TypeError, ValueError):
        return
    for key, value in kwargs.items():
        if key not in params or value is None:
            continue
        ann = params[key].annotation
        if not isinstance(ann, str):
            ann = getattr(ann, "__name__", "")
        parts = {a.strip() for a in ann.split("|")} - {"None"}
        if parts == {"bool"} and not isinstance(value, bool):
            raise ConfigError(
                f"{where}.{key}: expected true or false, got {_show(value)}; write {key} = true or "
                f"{key} = false (no quotes)."
            )
        if parts and parts <= _NUMBER_TYPES:
            _number(value, f"{where}.{key}")


def _build(
    spec: dict[str, Any],
    source: str,
    path: str,
    base: Path,
    registry: Mapping[str, type],
    kind: str,
) -> Any:
    where = f"{source}: {path}"
    if "type" not in spec:
        raise ConfigError(
            f"{where}: missing key 'type'; expected one of {sorted(registry)} or "
            "'package.module:attr'."
        )
    type_name = spec.pop("type")
    if isinstance(type_name, str) and type_name in registry:
        factory: Any = registry[type_name]
    elif isinstance(type_name, str) and ":" in type_name:
        factory = resolve_ref(type_name, f"{where}.type: ", base)
    else:
        raise ConfigError(
            f"{where}.type: unknown {kind} type {_show(type_name)}; expected one of "
            f"{sorted(registry)} or 'package.module:attr'."
        )
    kwargs = {k: _param(k, v, source, key_path(path, k), base) for k, v in spec.items()}
    if isinstance(type_name, str) and type_name in registry:
        _check_annotated_types(factory, kwargs, where)
        for k, v in kwargs.items():
            if isinstance(v, list):
                _numeric_list(v, key_path(where, k))
    if kind == "term" and not kwargs and _is_term_function(factory):
        return FunctionTerm(factory)
    if not callable(factory) or (
        not inspect.isclass(factory) and isinstance(factory, (Term, Potential))
    ):
        if kwargs:
            raise ConfigError(
                f"{where}: {_show(type_name)} is an object, not a constructor; it takes no "
                f"parameters but got {sorted(kwargs)}."
            )
        obj = factory
    else:
        _check_kwargs(factory, kwargs, where)
        try:
            obj = factory(**kwargs)
        except RewardlabError as exc:
            raise ConfigError(f"{where}: {one_line(exc)}") from exc
        except (TypeError, ValueError, OverflowError) as exc:
            raise ConfigError(
                f"{where}: cannot build {_show(type_name)}: {one_line(exc)}."
            ) from exc
    if kind == "term" and not isinstance(obj, Term):
        if callable(obj):
            return FunctionTerm(obj)
        raise ConfigError(
            f"{where}: {_show(type_name)} did not produce a reward term, got {_show(obj)}."
        )
    return obj


def _is_term_function(obj: Any) -> bool:
    """A plain function with a required positional parameter is a term ``f(transition)``."""
    if inspect.isclass(obj) or isinstance(obj, (Term, Potential)) or not callable(obj):
        return False
    try:
        params = inspect.signature(obj).parameters.values()
    except (TypeError, ValueError):
        return False
    return any(
        p.default is inspect.Parameter.empty
        and p.kind in (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
        for p in params
    )


def _check_kwargs(factory: Any, kwargs: dict[str, Any], where: str) -> None:
    try:
        sig = inspect.signature(factory)
    except (TypeError, ValueError):
        return
    params = sig.parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return
    allowed = [n for n, p in params.items() if p.kind is not inspect.Parameter.VAR_POSITIONAL]
    unknown = sorted(set(kwargs) - set(allowed))
    if unknown:
        raise ConfigError(
            f"{where}: unknown key(s) {unknown} for {getattr(factory, '__name__', factory)}; "
            f"allowed: {allowed}."
        )
    missing = [
        n
        for n, p in params.items()
        if p.default is inspect.Parameter.empty
        and p.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
        and n not in kwargs
    ]
    if missing:
        raise ConfigError(
            f"{where}: missing required key(s) {missing} for "
            f"{getattr(factory, '__name__', factory)}."
        )


def _param(key: str, value: Any, source: str, path: str, base: Path) -> Any:
    if key == "potential":
        if isinstance(value, str):
            return resolve_ref(value, f"{source}: {path}: ", base)
        if isinstance(value, Mapping):
            return _build(dict(value), source, path, base, _POTENTIAL_TYPES, "potential")
        if isinstance(value, list):
            return value
        raise ConfigError(
            f"{source}: {path}: expected 'package.module:attr', a table with a 'type', or a list "
            f"of values, got {_show(value)}."
        )
    if key in _CALLABLE_PARAMS and isinstance(value, str) and _REF.match(value):
        return resolve_ref(value, f"{source}: {path}: ", base)
    if key in _ARRAY_FILE_PARAMS and isinstance(value, str):
        file = (base / value).resolve()
        if file.suffix != ".npy" or not file.is_file():
            raise ConfigError(
                f"{source}: {path}: expected a list of numbers or an existing .npy file, got "
                f"{_show(value)} (resolved to {file})."
            )
        return load_npy(file, f"{source}: {path}")
    return value
