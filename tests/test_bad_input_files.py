"""Bad input files: the exact limits, the exact messages, and work bounded before it is done."""

from __future__ import annotations

import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from fuzz_harness import run_cli

import rewardlab as rl
from rewardlab import files
from rewardlab.errors import ConfigError
from rewardlab.files import (
    MAX_ARRAY_ELEMENTS,
    MAX_CONFIG_VALUES,
    MAX_NESTING_DEPTH,
    MAX_TEXT_BYTES,
    check_config_tree,
    load_array_file,
    load_npy,
    load_npz,
    parse_toml,
    parse_yaml,
    read_text_file,
)
from rewardlab.irl.demos import Demonstrations
from rewardlab.mdp import load_gridworld
from rewardlab.mdp.constructors import MAX_MAP_CELLS
from rewardlab.study.spec import load_study

CORPUS = Path(__file__).resolve().parent / "fuzz_corpus"
TASK = '[terms.task]\ntype = "env_reward"\n'


def nested(n: int) -> object:
    """A list nested ``n`` levels deep: nested(1) == [1]."""
    value: object = 1
    for _ in range(n):
        value = [value]
    return value


def _depth(value: object) -> int:
    n = 0
    while isinstance(value, list):
        n += 1
        value = value[0] if value else None
    return n


# ------------------------------------------------------------------------------------- limits ---


def test_nesting_limit_is_exact_in_python_toml_and_yaml() -> None:
    # the top-level table is level 1, so a list under it may nest MAX - 1 levels
    check_config_tree({"x": nested(MAX_NESTING_DEPTH - 1)}, "s")
    with pytest.raises(ConfigError, match=r"s: x(\[0\]){31}: nested more than 32"):
        check_config_tree({"x": nested(MAX_NESTING_DEPTH)}, "s")
    ok = MAX_NESTING_DEPTH - 1
    assert _depth(parse_toml("x = " + "[" * ok + "]" * ok, "t.toml")["x"]) == ok
    with pytest.raises(ConfigError, match=r"t\.toml: x.*nested more than 32 levels"):
        parse_toml("x = " + "[" * (ok + 1) + "]" * (ok + 1), "t.toml")
    assert _depth(parse_yaml("x: " + "[" * ok + "]" * ok, "t.yaml")["x"]) == ok
    with pytest.raises(ConfigError, match=r"t.yaml: x(\[0\]){31} \(line 1\): nested more than 32"):
        parse_yaml("x: " + "[" * (ok + 1) + "]" * (ok + 1), "t.yaml")


def test_parse_results_are_the_documents() -> None:
    assert parse_yaml("a: [1, 2]\nb: {c: x}\n", "s") == {"a": [1, 2], "b": {"c": "x"}}
    assert parse_toml('a = [1, 2]\n[b]\nc = "x"\n', "s") == {"a": [1, 2], "b": {"c": "x"}}
    # merge keys and anchors are still YAML: only duplicate keys are refused
    doc = parse_yaml("base: &b {x: 1}\nmine:\n  <<: *b\n  y: 2\n", "s")
    assert doc["mine"] == {"x": 1, "y": 2}


def test_text_size_limit_is_exact(tmp_path: Path) -> None:
    path = tmp_path / "r.toml"
    pad = MAX_TEXT_BYTES - len(TASK)
    path.write_text(TASK + "#" * (pad - 1) + "\n")
    assert path.stat().st_size == MAX_TEXT_BYTES
    assert rl.load_reward(path).names == ["task"]
    path.write_text(TASK + "#" * pad + "\n")
    with pytest.raises(ConfigError, match=r"r.toml: the reward file is 1048577 bytes, more than"):
        rl.load_reward(path)


def test_value_count_limit_counts_yaml_aliases_expanded() -> None:
    # r is a list of 999 scalars (1000 values); t holds 998 aliases of it: 1 + 998 * 1000 values,
    # and the document 1 + 2 keys + 1000 + 998001 = 999004 values, under the limit
    doc = "r: &r [" + ", ".join(["0"] * 999) + "]\nt: [" + ", ".join(["*r"] * 998) + "]\n"
    assert len(parse_yaml(doc, "s")["t"]) == 998
    # with 1000 aliases of a 1001-value list, t alone is 1 + 1000 * 1001 = 1001001 values
    doc = "r: &r [" + ", ".join(["0"] * 1000) + "]\nt: [" + ", ".join(["*r"] * 1000) + "]\n"
    with pytest.raises(
        ConfigError,
        match=f"s: t \\(line 2\\) expands to 1001001 values, more than the limit of "
        f"{MAX_CONFIG_VALUES}",
    ):
        parse_yaml(doc, "s")


def test_alias_bomb_is_refused_without_expanding() -> None:
    text = (CORPUS / "reward_yaml_billion_laughs.yaml").read_text()
    tracemalloc.start()
    try:
        with pytest.raises(ConfigError, match=r"a5 \(line 6\) expands to 1111111 values"):
            parse_yaml(text, "bomb.yaml")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 5_000_000


def test_huge_declared_array_is_refused_before_allocating(tmp_path: Path) -> None:
    tracemalloc.start()
    try:
        with pytest.raises(ConfigError, match=r"\(1000, 1000, 1000\) = 1000000000 elements"):
            load_npy(CORPUS / "npy_1e9_elements_declared.npy", "--potential")
        with pytest.raises(ConfigError, match=r"truncated.*800000000 bytes.*only 0 bytes"):
            Demonstrations.load(CORPUS / "demos_member_shorter_than_header.npz")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 5_000_000
    # the limit itself is exact
    np.save(tmp_path / "ok.npy", np.zeros(10, dtype=np.uint8))
    assert load_npy(tmp_path / "ok.npy", "x", max_elements=10).shape == (10,)
    with pytest.raises(ConfigError, match="more than the limit of 9"):
        load_npy(tmp_path / "ok.npy", "x", max_elements=9)
    assert MAX_ARRAY_ELEMENTS == 10**8


def test_map_cell_limit(tmp_path: Path) -> None:
    side = int(MAX_MAP_CELLS**0.5)
    path = tmp_path / "big.txt"
    path.write_text(("." * (side + 1) + "\n") * side)
    with pytest.raises(ConfigError, match=f"big.txt: the grid map has {side * (side + 1)} cells"):
        load_gridworld(path, gamma=0.9)


# ----------------------------------------------------------------------------------- messages ---


def test_non_utf8_names_offset_and_line(tmp_path: Path) -> None:
    path = tmp_path / "r.toml"
    path.write_bytes(b"# ok\n# caf\xe9\n" + TASK.encode())
    with pytest.raises(ConfigError, match=r"byte b'\\xe9' at offset 10 \(line 2\)"):
        rl.load_reward(path)
    with pytest.raises(ConfigError, match=r"r\.toml: the study file is not UTF-8"):
        load_study(path)
    with pytest.raises(ConfigError, match="the grid map file is not UTF-8"):
        read_text_file(path, "grid map file")


def test_yaml_duplicate_key_names_the_key_path(tmp_path: Path) -> None:
    path = tmp_path / "r.yaml"
    path.write_text("terms:\n  effort:\n    type: action_cost\n    scale: 0.1\n    scale: 1.0\n")
    with pytest.raises(
        ConfigError,
        match=r"r\.yaml: terms\.effort\.scale: key 'scale' is given twice .*line 4 and line 5",
    ):
        rl.load_reward(path)


@pytest.mark.parametrize("value", ['"no"', '"false"', "0", "1"])
def test_ill_typed_booleans_are_refused(tmp_path: Path, value: str) -> None:
    path = tmp_path / "r.toml"
    path.write_text(f'[terms.s]\ntype = "success_bonus"\non_termination_only = {value}\n')
    with pytest.raises(ConfigError, match=r"terms\.s\.on_termination_only: expected true or false"):
        rl.load_reward(path)
    path.write_text('[terms.s]\ntype = "success_bonus"\non_termination_only = true\n')
    assert rl.load_reward(path)["s"].on_termination_only is True


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ('type = "table_reward"\ntable = [[1, 2], [3]]',
         r"terms.t.table: ragged array: \[0\] has shape \(2,\) but \[1\] has shape \(1,\)"),
        ('type = "table_reward"\ntable = [[1, 2], [3, "x"]]',
         r"terms.t.table\[1\]\[1\]: expected a"),
        ('type = "table_reward"\ntable = []', "terms.t.table: an empty list"),
        ('type = "table_reward"\ntable = [1, nan]', r"terms.t.table\[1\]: expected a finite"),
        ('type = "region_penalty"\nposition = 0\nlow = [0]\nhigh = [true]',
         r"terms.t.high\[0\]: expected a number, got True"),
        ('type = "action_cost"\nscale = "big"', "terms.t.scale: expected a number, got 'big'"),
    ],
)  # fmt: skip
def test_ragged_and_non_numeric_parameters(tmp_path: Path, body: str, message: str) -> None:
    path = tmp_path / "r.toml"
    path.write_text(f"[terms.t]\n{body}\n")
    with pytest.raises(ConfigError, match=message):
        rl.load_reward(path)


def test_table_from_npy_is_read_safely(tmp_path: Path) -> None:
    np.save(tmp_path / "table.npy", np.array([0.0, 1.0, 2.0]))
    (tmp_path / "r.toml").write_text('[terms.t]\ntype = "table_reward"\ntable = "table.npy"\n')
    assert rl.load_reward(tmp_path / "r.toml")["t"].table.tolist() == [0.0, 1.0, 2.0]
    np.save(tmp_path / "table.npy", np.array([None, 1]), allow_pickle=True)
    with pytest.raises(ConfigError, match=r"r.toml: terms.t.table: .*table.npy: holds Python obj"):
        rl.load_reward(tmp_path / "r.toml")


def test_arrays_round_trip_every_layout(tmp_path: Path) -> None:
    arrays = {
        "big_endian": np.arange(6, dtype=">f8").reshape(2, 3),
        "fortran": np.asfortranarray(np.arange(6, dtype=np.int32).reshape(2, 3)),
        "bool": np.array([True, False]),
        "scalar": np.array(3.5),
        "empty": np.zeros((0, 3)),
    }
    for name, arr in arrays.items():
        np.save(tmp_path / f"{name}.npy", arr)
        got = load_npy(tmp_path / f"{name}.npy", name)
        assert got.dtype == arr.dtype and got.shape == arr.shape
        np.testing.assert_array_equal(got, arr)
        assert got.flags.writeable
    np.savez_compressed(tmp_path / "all.npz", **arrays)
    got_all = load_npz(tmp_path / "all.npz", "all")
    assert sorted(got_all) == sorted(arrays)
    for name, arr in arrays.items():
        np.testing.assert_array_equal(got_all[name], arr)
    assert isinstance(load_array_file(tmp_path / "all.npz", "x"), dict)
    assert isinstance(load_array_file(tmp_path / "bool.npy", "x"), np.ndarray)


def test_truncated_npy_says_how_much_is_missing() -> None:
    with pytest.raises(
        ConfigError, match=r"npy_truncated.npy: truncated: .*\(40 bytes\) but only 31 bytes"
    ):
        load_npy(CORPUS / "npy_truncated.npy", "--potential")


def test_nan_is_refused_unless_asked_for(tmp_path: Path) -> None:
    np.save(tmp_path / "n.npy", np.array([[0.0, 1.0], [np.nan, np.inf]]))
    with pytest.raises(ConfigError, match=r"2 non-finite value\(s\), the first nan at index \(1,"):
        load_npy(tmp_path / "n.npy", "x")
    assert np.isnan(load_npy(tmp_path / "n.npy", "x", allow_nonfinite=True)[1, 0])


def test_learned_reward_files_are_read_safely(tmp_path: Path) -> None:
    from rewardlab.irl import load_reward_term as load_reward

    with pytest.raises(ConfigError, match="never unpickles"):
        load_reward(CORPUS / "npy_pickled_object_array.npy")
    text_npz = r"load_reward_term: .*demos_that_is_text\.npz: not an \.npy"
    with pytest.raises(ConfigError, match=text_npz):
        load_reward(CORPUS / "demos_that_is_text.npz")
    np.save(tmp_path / "t.npy", np.array([0.0, 1.0]))
    assert load_reward(tmp_path / "t.npy").table.tolist() == [0.0, 1.0]


def test_every_limit_is_a_module_constant() -> None:
    assert (files.MAX_TEXT_BYTES, files.MAX_NESTING_DEPTH, files.MAX_CONFIG_VALUES) == (
        2**20, 32, 10**6,
    )  # fmt: skip
    assert files.MAX_NPZ_MEMBERS == 64 and MAX_MAP_CELLS == 250_000


# ------------------------------------------------------------------------------------- CLIs ---


def test_verify_refuses_a_potential_for_another_map(tmp_path: Path) -> None:
    (tmp_path / "chain.txt").write_text("S...G\n")
    np.save(tmp_path / "phi.npy", np.zeros(6))
    code, _, err = run_cli(
        ["verify", str(tmp_path / "chain.txt"), "--potential", str(tmp_path / "phi.npy")]
    )
    assert code == 2
    assert "phi.npy: this MDP (5 states, 4 actions) needs an array of shape (5,)" in err
    assert "got (6,)" in err
    np.save(tmp_path / "phi.npy", -np.arange(5.0)[::-1])  # a valid potential, 0 at the goal
    code, out, _ = run_cli(
        ["verify", str(tmp_path / "chain.txt"), "--potential", str(tmp_path / "phi.npy")]
    )
    assert code == 0 and "5 states" in out


def test_verify_refuses_a_non_numeric_cell_reward(tmp_path: Path) -> None:
    (tmp_path / "chain.txt").write_text("S...G\n")
    code, _, err = run_cli(
        ["verify", str(tmp_path / "chain.txt"), "--reward", "G=abc",
         "--potential", str(CORPUS / "npy_valid_potential.npy")]
    )  # fmt: skip
    assert code == 2 and "chain.txt: gridworld: the reward of cell 'G' must be a number" in err


def test_irl_true_reward_and_features_are_read_safely(tmp_path: Path) -> None:
    base = ["irl", "--env", str(CORPUS / "map_valid_chain.txt"),
            "--demos", str(CORPUS / "demos_valid.npz"),
            "--out", str(tmp_path / "o"), "--max-iter", "2"]  # fmt: skip
    code, _, err = run_cli([*base, "--true-reward", str(CORPUS / "npy_raw_pickle.npy")])
    assert code == 2 and "--true-reward: " in err and "a Python pickle" in err
    code, _, err = run_cli([*base, "--features", str(CORPUS / "npy_strings.npy")])
    assert code == 2 and "--features: " in err and "dtype <U1" in err


def test_the_real_command_prints_one_line_and_exits_2(tmp_path: Path) -> None:
    """In a child process, as a user runs it: no traceback, one line on stderr."""
    proc = subprocess.run(
        [sys.executable, "-m", "rewardlab", "diagnose", "FrozenLake-v1", "--reward",
         str(CORPUS / "reward_deep_nested_array.toml")],
        capture_output=True, text=True, timeout=60, cwd=Path(__file__).resolve().parents[1],
    )  # fmt: skip
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "reward_deep_nested_array.toml: arrays or tables nested" in lines[0]


def test_irl_out_that_is_a_file_is_refused_before_training(tmp_path: Path) -> None:
    (tmp_path / "taken").write_text("")
    code, _, err = run_cli(
        ["irl", "--env", str(CORPUS / "map_valid_chain.txt"),
         "--demos", str(CORPUS / "demos_valid.npz"), "--out", str(tmp_path / "taken")]
    )  # fmt: skip
    assert code == 2 and "taken: exists and is not a directory" in err


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("{a: 1, a: 2}", r"s: a: key 'a' is given twice .*line 1 and line 1"),
        ('a: 1\n"a": 2\n', r"s: a: key 'a' is given twice .*line 1 and line 2"),
        ("x: 1\n01: 2\n1: 3\n", r"s: line 3: key 1 is given twice .*first on line 2"),
    ],
)
def test_yaml_duplicate_keys_as_yaml_defines_them(text: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        parse_yaml(text, "s")


def test_yaml_keys_that_only_look_alike_are_distinct() -> None:
    assert parse_yaml('1: a\n"1": b\n', "s") == {1: "a", "1": "b"}
    assert parse_yaml("b: &b {x: 1}\nm: {<<: *b, x: 2}\n", "s")["m"] == {"x": 2}


@pytest.mark.parametrize(
    ("flag", "shape", "message"),
    [
        ("--true-reward", (7,), "needs a reward table of shape (5,), (5, 4) or (5, 4, 5), got (7"),
        ("--features", (3, 2), "needs state features (5, F) or state-action features (5, 4, F)"),
    ],
)
def test_irl_arrays_for_another_mdp_are_refused_before_training(
    tmp_path: Path, flag: str, shape: tuple[int, ...], message: str
) -> None:
    np.save(tmp_path / "x.npy", np.zeros(shape))
    code, out, err = run_cli(
        ["irl", "--env", str(CORPUS / "map_valid_chain.txt"),
         "--demos", str(CORPUS / "demos_valid.npz"), "--out", str(tmp_path / "o"),
         flag, str(tmp_path / "x.npy")]
    )  # fmt: skip
    assert code == 2 and f"{flag} {tmp_path / 'x.npy'}: this MDP" in err and message in err
    assert out == "" and not (tmp_path / "o" / "reward.npz").exists()


def test_yaml_depth_counts_aliases_expanded() -> None:
    """A chain of aliases, each one level deeper, nests as deep as it expands, not as it reads."""
    chain = "a0: &a0 [1]\n" + "".join(f"a{i}: &a{i} [*a{i - 1}]\n" for i in range(1, 31))
    assert _depth(parse_yaml(chain, "s")["a30"]) == 31  # 31 lists under the top-level table
    chain += "a31: &a31 [*a30]\n"
    with pytest.raises(ConfigError, match=r"s: a31\[0\] \(line 32\): the alias \*a30 nests 33"):
        parse_yaml(chain, "s")
