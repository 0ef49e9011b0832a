"""Public names that load on first use (PEP 562), so ``import rewardlab`` stays cheap.

Every package ``__init__`` of rewardlab lists its public names as ordinary imports inside an
``if TYPE_CHECKING:`` block — what type checkers and readers see — and ends with::

    __getattr__, __dir__ = lazy_exports(__name__, __file__)

:func:`lazy_exports` reads that block once (with :mod:`ast`, on the first attribute asked for) and
imports the module that defines a name only when the name is first used; the value is then cached
in the package's namespace, so later look-ups cost nothing. The import statements are the one
list of what a package exports: adding a line to the block adds a lazy name, there is no second
table to keep in step. ``from X import name`` where ``X`` is the package itself names a
sub-package or sub-module (``from rewardlab import mdp``).

:class:`LazyPackage` keeps a public function from being replaced by the sub-module of the same
name when that sub-module is imported (``rewardlab.lint`` the function, not ``lint.py``).
:func:`callable_package` makes a capability's package callable as its verb, so that
``rl.verify(mdp, phi)`` runs :func:`rewardlab.verify.invariance` while ``rl.verify.fit_potential``
still reaches the package's other tools.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

__all__ = ["LazyPackage", "VerbPackage", "callable_package", "exported_names", "lazy_exports"]


def _is_type_checking(test: Any) -> bool:
    import ast

    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def exported_names(source_file: str | Path) -> dict[str, tuple[str, str]]:
    """``{public name: (module, attribute)}`` from the ``if TYPE_CHECKING:`` imports of a file.

    Only absolute ``from MODULE import NAME [as ALIAS]`` statements count.
    """
    import ast

    tree = ast.parse(Path(source_file).read_text(encoding="utf-8"), filename=str(source_file))
    out: dict[str, tuple[str, str]] = {}
    for node in tree.body:
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            for stmt in node.body:
                if isinstance(stmt, ast.ImportFrom) and stmt.level == 0 and stmt.module:
                    for alias in stmt.names:
                        out[alias.asname or alias.name] = (stmt.module, alias.name)
    return out


def _resolve(package: str, module: str, attr: str) -> Any:
    if module == package:
        return importlib.import_module(f"{package}.{attr}")
    mod = importlib.import_module(module)
    try:
        return getattr(mod, attr)
    except AttributeError:
        return importlib.import_module(f"{module}.{attr}")


def lazy_exports(
    package: str, source_file: str, renamed: dict[str, str] | None = None
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The ``(__getattr__, __dir__)`` pair of a package whose public names load on first use.

    ``package`` is the package's ``__name__`` and ``source_file`` its ``__file__``; the names are
    those imported under ``if TYPE_CHECKING:`` in that file (:func:`exported_names`).
    ``renamed`` maps names of earlier releases to ``"module:attr"``: using one warns
    (``DeprecationWarning``, listed in CHANGELOG.md) and returns the new object.
    """
    table: dict[str, tuple[str, str]] = {}

    def names() -> dict[str, tuple[str, str]]:
        if not table:
            table.update(exported_names(source_file))
        return table

    def __getattr__(name: str) -> Any:
        if renamed and name in renamed:
            import warnings

            module, attr = renamed[name].split(":")
            warnings.warn(
                f"{package}.{name} is renamed {module}.{attr} (CHANGELOG.md); the old name will "
                "be removed.",
                DeprecationWarning,
                stacklevel=2,
            )
            return getattr(importlib.import_module(module), attr)
        target = names().get(name)
        if target is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = _resolve(package, *target)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(names()))

    module = sys.modules[package]
    vars(module)["__lazy_names__"] = names
    module.__class__ = LazyPackage
    return __getattr__, __dir__


class LazyPackage(ModuleType):
    """A package with lazy public names whose sub-modules never shadow a public name.

    Python binds a sub-module onto its parent package when the sub-module is first imported. Where
    a public name is a function defined in a sub-module of the same name (``rewardlab.lint.lint``,
    ``rewardlab.verify.invariance.invariance``), that binding would replace the function by the
    module, depending on what was imported first. This class keeps the public name; the sub-module
    stays reachable with ``from package.module import name``, ``importlib.import_module`` and
    ``sys.modules`` (``import package.module as m`` gives the public name, as it always did).
    """

    def __setattr__(self, name: str, value: Any) -> None:
        if isinstance(value, ModuleType) and value.__name__ == f"{self.__name__}.{name}":
            table = vars(self).get("__lazy_names__")
            target = table().get(name) if table is not None else None
            if target is not None and target != (self.__name__, name):
                return
        super().__setattr__(name, value)


class VerbPackage(LazyPackage):
    """A package that can be called: ``package(*args, **kwargs)`` runs its ``__verb__`` function."""

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return getattr(self, self.__verb__)(*args, **kwargs)

    __verb__: str


def callable_package(package: str, verb: str) -> None:
    """Make ``sys.modules[package]`` callable as its function ``verb`` (e.g. ``rl.verify(...)``).

    Why: public verbs are functions (``rl.lint``, ``rl.diagnose``, ``rl.epic_distance``), but
    ``rl.verify`` was published as a package (``rl.verify.invariance(...)``). Calling the package
    runs its verb, so both spellings work.
    """
    module = sys.modules[package]
    module.__class__ = VerbPackage
    vars(module)["__verb__"] = verb
