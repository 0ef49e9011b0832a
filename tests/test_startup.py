"""Start-up: ``import rewardlab`` loads no heavy dependency, and every public name still resolves.

Not a timing test (timings live in ``benchmarks/startup.py``): these check *which* modules load, in
a fresh interpreter, which is what makes start-up fast or slow.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import rewardlab
from rewardlab.lazy import exported_names

ROOT = Path(__file__).resolve().parents[1]
HEAVY = (
    "scipy.stats", "scipy.optimize", "torch", "stable_baselines3", "ray", "matplotlib", "numba"
)  # fmt: skip
PACKAGES = sorted(
    p.parent.relative_to(ROOT).as_posix().replace("/", ".")
    for p in (ROOT / "rewardlab").rglob("__init__.py")
)


def _modules_after(code: str) -> set[str]:
    probe = f"{code}\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run(
        [sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


def test_import_rewardlab_loads_no_heavy_module() -> None:
    loaded = _modules_after("import rewardlab")
    assert not {m for m in loaded if m.split(".")[0] == "rewardlab"} - {
        "rewardlab", "rewardlab.envs", "rewardlab.envs.registration", "rewardlab.lazy",
    }  # fmt: skip
    for heavy in HEAVY:
        assert heavy not in loaded, f"import rewardlab imported {heavy}"


def test_cli_help_loads_no_heavy_module() -> None:
    loaded = _modules_after("import sys\nfrom rewardlab.cli import build_parser\nbuild_parser()")
    for heavy in HEAVY:
        assert heavy not in loaded, f"building the CLI parser imported {heavy}"


def test_known_hack_envs_are_registered_without_loading_them() -> None:
    loaded = _modules_after(
        "import gymnasium as gym, rewardlab\n"
        "assert {'rewardlab/BoatRace-v0', 'rewardlab/ProgressChain-v0'} <= set(gym.registry)"
    )
    assert "rewardlab.envs.boat_race" not in loaded


@pytest.mark.parametrize("package", PACKAGES)
def test_every_public_name_resolves_and_dir_lists_it(package: str) -> None:
    module = __import__(package, fromlist=["_"])
    names = set(getattr(module, "__all__", ()))
    assert names <= set(dir(module)), names - set(dir(module))
    for name in sorted(names):
        assert getattr(module, name) is not None
    lazy = exported_names(module.__file__)
    # every lazily exported name is public, and names the object its import line says
    assert set(lazy) <= names, set(lazy) - names
    for name, (source, attr) in lazy.items():
        if source == package:
            continue
        value, expected = getattr(module, name), getattr(__import__(source, fromlist=["_"]), attr)
        assert value is expected, (name, value, expected)


def test_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = rewardlab.nope  # type: ignore[attr-defined]


def test_verbs_stay_functions_whatever_was_imported_first() -> None:
    # importing rewardlab.diagnose.cli / rewardlab.lint first would bind the sub-module onto the
    # parent package; the public function must stay what the name means
    out = subprocess.run(
        [sys.executable, "-c",
         "import numpy as np, rewardlab as rl, rewardlab.diagnose.cli, rewardlab.verify.cli\n"
         "import rewardlab.lint, rewardlab.verify.invariance\n"
         "from rewardlab.verify import invariance\n"
         "assert callable(rl.lint) and rl.lint.__module__ == 'rewardlab.lint'\n"
         "assert invariance is rl.verify.invariance and invariance.__name__ == 'invariance'\n"
         "import gymnasium as gym\n"
         "mdp = rl.mdp.gridworld(['S..G'], gamma=0.9)\n"
         "print(rl.verify(mdp, potential=-np.array([3.0, 2, 1, 0])).invariant)\n"
         "r = rl.Reward({'task': rl.terms.EnvReward()})\n"
         "d = rl.diagnose(gym.make('FrozenLake-v1'), r, episodes=3, seed=0)\n"
         "print(d.episodes, rl.diagnose.__module__)"],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "3", "rewardlab.diagnose.core"]
