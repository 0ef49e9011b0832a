"""The house rules that keep the code consolidated, checked on the source itself.

- no ``_private`` name or ``_private`` module of rewardlab is imported by another module;
- the packages ("rooms") import each other in one direction: no cycle at module level;
- one JSON convention (:mod:`rewardlab.jsonable`), one name per concept, scoped user imports.
"""

from __future__ import annotations

import ast
import json
import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import rewardlab as rl
from rewardlab.config import import_path, load_reward, resolve_ref
from rewardlab.errors import TermShapeError
from rewardlab.jsonable import dumps, to_jsonable
from rewardlab.transition import Transition

PACKAGE = Path(rl.__file__).resolve().parent

ALLOWED_PRIVATE: set[tuple[str, str | None]] = set()


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(top_level_only: bool):
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        nodes = tree.body if top_level_only else list(ast.walk(tree))
        for node in nodes:
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                yield path, node.module, [a.name for a in node.names]
            elif isinstance(node, ast.Import):
                for a in node.names:
                    yield path, a.name, []


def _private(part: str) -> bool:
    return part.startswith("_") and not part.startswith("__")


def test_no_private_name_or_module_is_imported_across_modules() -> None:
    offenders = []
    for path, module, names in _imports(top_level_only=False):
        if not module.startswith("rewardlab"):
            continue
        if any(_private(p) for p in module.split(".")) and (module, None) not in ALLOWED_PRIVATE:
            offenders.append(f"{_module_name(path)} imports module {module}")
        for name in names:
            if _private(name) and (module, name) not in ALLOWED_PRIVATE:
                offenders.append(f"{_module_name(path)} imports {module}.{name}")
    assert offenders == []


def test_packages_import_each_other_in_one_direction() -> None:
    def room(module: str) -> str:
        return ".".join(module.split(".")[:2])

    edges: dict[str, set[str]] = {}
    for path, module, _ in _imports(top_level_only=True):
        src, dst = room(_module_name(path)), room(module)
        if module.startswith("rewardlab.") and src != dst and "rewardlab" not in (src, dst):
            edges.setdefault(src, set()).add(dst)

    def reaches(a: str, b: str, seen: set[str]) -> bool:
        for n in edges.get(a, ()):
            if n == b or (n not in seen and reaches(n, b, seen | {n})):
                return True
        return False

    cycles = sorted(f"{a} -> {b} -> {a}" for a in edges for b in edges[a] if reaches(b, a, {b}))
    assert cycles == []
    # the reverse direction would be a cycle; these two are the ones that existed before
    assert "rewardlab.shaping" not in edges["rewardlab.terms"]
    assert "rewardlab.terms" in edges["rewardlab.shaping"]


def test_to_jsonable_has_one_convention() -> None:
    out = to_jsonable(
        {"nan": math.nan, "inf": np.float64(-np.inf), 1: (np.int64(2), np.bool_(True)),
         "arr": np.array([[0.5]]), "path": Path("a/b"), "none": None}
    )  # fmt: skip
    assert out == {"nan": None, "inf": None, "1": [2, True], "arr": [[0.5]], "path": "a/b",
                   "none": None}  # fmt: skip
    assert json.loads(dumps({"x": math.inf, "y": 1.25})) == {"x": None, "y": 1.25}


def test_verify_report_json_uses_null_for_an_unbounded_shaped_value() -> None:
    # a +1 self-loop at gamma = 1: the shaped values diverge (as in test_verify)
    p = np.zeros((2, 2, 2))
    p[0, 0, 1] = 1.0  # action 0: go to the terminal state
    p[0, 1, 0] = 1.0  # action 1: stay
    p[1, :, 1] = 1.0
    mdp = rl.mdp.TabularMDP(p, np.zeros((2, 2)), 1.0, terminal=[1])
    shaping = np.zeros((2, 2, 2))
    shaping[0, 1, 0] = 1.0
    rep = rl.verify.invariance(mdp, shaping=shaping)
    assert rep.shaped_unbounded and rep.identity_error == math.inf
    d = rep.to_dict()
    assert d["shaped_unbounded"] is True and d["identity_error"] is None
    json.dumps(d, allow_nan=False)


def test_one_soft_value_iteration_and_two_named_visitation_conventions() -> None:
    assert rl.irl.soft_value_iteration is rl.mdp.soft_value_iteration
    p = np.zeros((2, 1, 2))
    p[0, 0] = [0.5, 0.5]
    p[1, 0, 1] = 1.0
    mdp = rl.mdp.TabularMDP(p, [[1.0], [0.0]], 0.9, terminal=[1], initial=[1.0, 0.0])
    res = rl.mdp.soft_value_iteration(mdp, horizon=3)
    v, q, pi = res
    assert v is res.values and q is res.q and pi is res.policy
    d, d_disc = rl.irl.visitation(mdp, pi)
    occ = rl.mdp.occupancy(mdp, pi)
    # per step: live mass 1, 0.5, 0.25; the terminal state keeps its mass only in visitation
    np.testing.assert_allclose(occ.per_step[:, 0], [1.0, 0.5, 0.25])
    np.testing.assert_allclose(d[:3, 0], occ.per_step[:, 0])
    np.testing.assert_allclose(d.sum(axis=1), 1.0)
    assert np.all(occ.per_step[:, 1] == 0.0)
    np.testing.assert_allclose(d_disc[0], occ.state[0])  # 1 + 0.9·0.5 + 0.81·0.25


def test_renamed_irl_names_warn_and_forward() -> None:
    for old, new in (("occupancy", "visitation"), ("load_reward", "load_reward_term")):
        with pytest.warns(DeprecationWarning, match=new):
            assert getattr(rl.irl, old) is getattr(rl.irl, new)
    with pytest.warns(DeprecationWarning, match="rewardlab.shaping.PotentialShaping"):
        assert rl.terms.PotentialShaping is rl.shaping.PotentialShaping
    assert rl.LintFinding is sys.modules["rewardlab.lint"].LintFinding
    assert not hasattr(rl, "Finding")
    assert rl.detect.Finding is not rl.LintFinding


def test_a_term_shared_by_two_rewards_keeps_both_names() -> None:
    shaping = rl.PotentialShaping(lambda obs: np.zeros(3), gamma=0.9)  # wrong shape: (3,)
    a = rl.Reward({"first": shaping})
    b = rl.Reward({"second": shaping})
    tr = Transition.single(np.zeros(1), 0, np.zeros(1), 0.0, False, False)
    where = "at env 0, episode step 0: the potential"
    with pytest.raises(TermShapeError, match=rf"^term 'first' {where}"):
        a.evaluate(tr)
    with pytest.raises(TermShapeError, match=rf"^term 'second' {where}"):
        b.evaluate(tr)


def test_import_path_is_scoped(tmp_path: Path) -> None:
    before = list(sys.path)
    (tmp_path / "scoped_user_mod_a.py").write_text("VALUE = 41\n")
    assert resolve_ref("scoped_user_mod_a:VALUE", base_dir=tmp_path) == 41
    assert sys.path == before
    with import_path(tmp_path, None):
        assert sys.path[0] == str(tmp_path.resolve())
    assert sys.path == before
    with pytest.raises(rl.errors.ConfigError, match="searched"):
        resolve_ref("scoped_user_mod_missing:VALUE", base_dir=tmp_path)


def test_reward_and_study_files_resolve_user_code_next_to_them(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    here = tmp_path / "project"
    here.mkdir()
    (here / "scoped_user_terms.py").write_text(
        "import numpy as np\n\ndef bonus(tr):\n    return np.full(tr.num_envs, 2.0)\n"
    )
    (here / "reward.toml").write_text('[terms.bonus]\ntype = "scoped_user_terms:bonus"\n')
    (here / "scoped_user_envs.py").write_text(
        "import gymnasium as gym\n\ndef make(**kw):\n    return gym.make('FrozenLake-v1', **kw)\n"
    )
    (here / "study.toml").write_text(
        'name = "scoped"\nseeds = 1\nbudget = 10\n[env]\nfactory = "scoped_user_envs:make"\n'
        'kwargs = { is_slippery = false }\n[variants.v]\nreward = "reward.toml"\n'
    )
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # relative paths resolve against the files, not the cwd
    before = list(sys.path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reward = load_reward(here / "reward.toml")
        study = rl.load_study(here / "study.toml")
    tr = Transition.single(np.zeros(1), 0, np.zeros(1), 0.0, False, False)
    assert reward.evaluate(tr)[0].tolist() == [2.0]
    built = study.variant("v").build_reward()
    assert built.evaluate(tr)[0].tolist() == [2.0]
    env = study.env.make()  # the factory next to the study file, outside run_study too
    spec = env.unwrapped.spec
    assert spec.id == "FrozenLake-v1" and spec.kwargs["is_slippery"] is False
    assert sys.path == before
