"""Write the hand-made nasty input files of this folder (run it from anywhere to regenerate).

Each file is named ``<kind>_<what it is>.<ext>``; ``kind`` says which loader reads it (``reward``,
``study``, ``npy``, ``npz``, ``demos``, ``map``). Files whose name contains ``_valid`` must load;
every other file must be refused with a rewardlab error (tests/test_fuzz_corpus.py).
"""

from __future__ import annotations

import io
import struct
import zipfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

OK_TERMS = '[terms.task]\ntype = "env_reward"\n'
STUDY = (
    'seeds = 1\nbudget = 200\n[env]\nid = "FrozenLake-v1"\n'
    '[variants.sparse]\nreward = { terms = { task = { type = "env_reward" } } }\n'
)


def npy_bytes(arr: np.ndarray, allow_pickle: bool = False) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=allow_pickle)
    return buf.getvalue()


def npz_bytes(**arrays: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def npy_with_header(header: str) -> bytes:
    """A version-1.0 .npy whose header dict is ``header`` (padded as numpy pads it)."""
    body = header.encode("latin1")
    pad = 64 - (10 + len(body) + 1) % 64
    body = body + b" " * pad + b"\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(body)) + body


def main() -> None:
    files: dict[str, bytes] = {}
    # reward files
    files["reward_non_utf8.toml"] = OK_TERMS.encode() + b"# caf\xe9 latin-1 comment\n"
    files["reward_valid_with_bom.toml"] = b"\xef\xbb\xbf" + OK_TERMS.encode()
    files["reward_deep_nested_array.toml"] = b"x = " + b"[" * 3000 + b"]" * 3000 + b"\n"
    files["reward_nested_40_levels.toml"] = (
        OK_TERMS.encode() + b"extra = " + b"[" * 40 + b"1" + b"]" * 40 + b"\n"
    )
    files["reward_ragged_table.toml"] = b'[terms.t]\ntype = "table_reward"\ntable = [[1, 2], [3]]\n'
    files["reward_string_in_table.toml"] = b'[terms.t]\ntype = "table_reward"\ntable = [1, "x"]\n'
    files["reward_non_numeric_goal.toml"] = (
        b'[terms.p]\ntype = "potential_shaping"\ngamma = 0.99\n'
        b'potential = { type = "negative_distance", position = 0, goal = ["far"] }\n'
    )
    files["reward_nan_weight.toml"] = OK_TERMS.encode() + b"weight = nan\n"
    files["reward_bool_as_string.toml"] = (
        b'[terms.s]\ntype = "success_bonus"\non_termination_only = "no"\n'
    )
    files["reward_bool_as_number.toml"] = b'[terms.s]\ntype = "action_cost"\nscale = true\n'
    files["reward_empty.toml"] = b""
    files["reward_control_character_key.toml"] = b'[terms.task]\ntype = "env_reward"\n"\\r" = []\n'
    files["reward_not_a_table.yaml"] = b"- just\n- a list\n"
    files["reward_yaml_duplicate_key.yaml"] = (
        b"terms:\n  task: {type: env_reward}\n  task: {type: action_cost, scale: 9}\n"
    )
    laughs = [b'a0: &a0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for i in range(1, 10):
        refs = ",".join([f"*a{i - 1}"] * 10)
        laughs.append(f"a{i}: &a{i} [{refs}]".encode())
    files["reward_yaml_billion_laughs.yaml"] = b"\n".join(laughs) + b"\nterms: *a9\n"
    table = [b"row: &r [0,0,0,0,0,0,0,0,0,0]"]
    for i in range(1, 9):
        refs = ",".join([f"*r{i - 1}" if i > 1 else "*r"] * 10)
        table.append(f"r{i}: &r{i} [{refs}]".encode())
    files["reward_yaml_1e9_element_table.yaml"] = (
        b"\n".join(table) + b"\nterms:\n  t: {type: table_reward, table: *r8}\n"
    )
    chain = "a0: &a0 [1]\n" + "".join(f"a{i}: &a{i} [*a{i - 1}]\n" for i in range(1, 1000))
    files["reward_yaml_alias_chain_1000_deep.yaml"] = (chain + "terms: {t: *a999}\n").encode()
    files["reward_yaml_recursive_alias.yaml"] = b"terms: &t\n  loop: *t\n"
    files["reward_yaml_python_object.yaml"] = b"terms: !!python/object/apply:os.system [echo hi]\n"
    files["reward_yaml_deep_nesting.yaml"] = b"terms: " + b"[" * 3000 + b"]" * 3000 + b"\n"
    files["reward_yaml_int_term_name.yaml"] = b"terms:\n  7: {type: env_reward}\n"
    files["reward_huge_int.yaml"] = (
        b"terms:\n  t: {type: action_cost, scale: " + b"9" * 400 + b"}\n"
    )
    scale = b"terms:\n  t: {type: action_cost, scale: %s}\n"
    files["reward_yaml_bad_int_tag.yaml"] = scale % b"!!int abc"
    files["reward_yaml_impossible_date.yaml"] = scale % b"2020-13-45"
    files["reward_yaml_date_value.yaml"] = scale % b"2020-01-01"
    files["reward_yaml_set_value.yaml"] = scale % b"!!set {a, b}"
    files["reward_yaml_binary_value.yaml"] = scale % b"!!binary AAAA"
    files["reward_yaml_20000_bit_integer.yaml"] = scale % (b"0b" + b"1" * 20000)
    files["reward_toml_5000_digit_integer.toml"] = OK_TERMS.encode() + b"weight = " + b"9" * 5000
    files["reward_toml_datetime_value.toml"] = OK_TERMS.encode() + b"weight = 1979-05-27\n"
    files["reward_npy_is_pickle.toml"] = (
        b'[terms.t]\ntype = "table_reward"\ntable = "npy_pickled_object_array.npy"\n'
    )
    # study files
    files["study_non_utf8.toml"] = STUDY.encode() + b'name = "\xff\xfe"\n'
    files["study_deep_nested_array.toml"] = STUDY.encode() + b"gamma = " + b"[" * 3000 + b"]" * 3000
    files["study_datetime_budget.toml"] = STUDY.replace("= 200", "= 07:32:00").encode()
    files["study_not_toml.toml"] = b"\x00\x01\x02 binary junk\n"
    files["study_clip_is_a_boolean.toml"] = STUDY.encode() + b"clip = false\n"
    files["study_variants_not_a_table.toml"] = b'variants = 3\n[env]\nid = "FrozenLake-v1"\n'
    # .npy files
    files["npy_valid_potential.npy"] = npy_bytes(np.zeros(5))
    files["npy_valid_fortran_order_shaping.npy"] = npy_bytes(np.asfortranarray(np.zeros((5, 4, 5))))
    files["npy_pickled_object_array.npy"] = npy_bytes(np.array([{"a": 1}], dtype=object), True)
    files["npy_raw_pickle.npy"] = b"\x80\x04\x95\x05\x00\x00\x00\x00\x00\x00\x00K\x01."
    files["npy_truncated.npy"] = npy_bytes(np.arange(5, dtype=float))[:-9]
    files["npy_header_only.npy"] = npy_bytes(np.arange(5, dtype=float))[:64]
    files["npy_that_is_a_zip.npy"] = npz_bytes(a=np.zeros(5))
    files["npy_that_is_text.npy"] = b"0 0 0 0 0\n"
    files["npy_nan.npy"] = npy_bytes(np.array([0.0, np.nan, 0.0, 0.0, 0.0]))
    files["npy_inf.npy"] = npy_bytes(np.array([0.0, 0.0, np.inf, 0.0, 0.0]))
    files["npy_complex.npy"] = npy_bytes(np.zeros(5, dtype=complex))
    files["npy_strings.npy"] = npy_bytes(np.array(["a", "b", "c", "d", "e"]))
    files["npy_structured.npy"] = npy_bytes(np.zeros(5, dtype=[("x", "f8"), ("y", "i4")]))
    files["npy_huge_declared_shape.npy"] = npy_with_header(
        "{'descr': '<f8', 'fortran_order': False, 'shape': (1000000000000,), }"
    )
    files["npy_1e9_elements_declared.npy"] = npy_with_header(
        "{'descr': '<f8', 'fortran_order': False, 'shape': (1000, 1000, 1000), }"
    )
    files["npy_corrupt_header.npy"] = npy_with_header("{'descr': <<<, 'shape': (5,) }")
    files["npy_empty_file.npy"] = b""
    files["npy_wrong_shape.npy"] = npy_bytes(np.zeros((2, 3)))
    files["npy_wrong_length.npy"] = npy_bytes(np.zeros(3))
    # .npz / demonstrations
    demos = {"states": np.array([0, 1, 2, 3, 4]), "actions": np.array([2, 2, 2, 2])}
    files["demos_valid.npz"] = npz_bytes(**demos)
    files["demos_pickled_states.npz"] = b""
    buf = io.BytesIO()
    np.savez(buf, states=np.array([object()], dtype=object), actions=np.array([0]))
    files["demos_pickled_states.npz"] = buf.getvalue()
    files["demos_that_is_text.npz"] = b"states,actions\n0,2\n"
    files["demos_that_is_npy.npz"] = npy_bytes(np.zeros(4))
    files["demos_truncated.npz"] = npz_bytes(**demos)[:-30]
    files["demos_float_states_nan.npz"] = npz_bytes(
        states=np.array([0.0, np.nan, 2.0]), actions=np.array([2, 2])
    )
    files["demos_missing_actions.npz"] = npz_bytes(states=np.array([0, 1]))
    files["demos_out_of_range_state.npz"] = npz_bytes(
        states=np.array([0, 99]), actions=np.array([2])
    )
    files["demos_negative_action.npz"] = npz_bytes(states=np.array([0, 1]), actions=np.array([-1]))
    files["demos_2d_actions.npz"] = npz_bytes(
        states=np.zeros((2, 3), dtype=int), actions=np.zeros((2, 3, 1), dtype=int)
    )
    zbuf = io.BytesIO()
    with zipfile.ZipFile(zbuf, "w") as zf:
        zf.writestr("states.npy", npy_bytes(np.array([0, 1])))
        zf.writestr("readme.txt", "not an array")
    files["demos_foreign_zip_member.npz"] = zbuf.getvalue()
    zbuf = io.BytesIO()
    with zipfile.ZipFile(zbuf, "w") as zf:
        zf.writestr(
            "states.npy",
            npy_with_header("{'descr': '<i8', 'fortran_order': False, 'shape': (10**9,), }"),
        )
        zf.writestr("actions.npy", npy_bytes(np.array([0])))
    files["demos_corrupt_member_header.npz"] = zbuf.getvalue()
    zbuf = io.BytesIO()
    with zipfile.ZipFile(zbuf, "w") as zf:
        zf.writestr(
            "states.npy",
            npy_with_header("{'descr': '<i8', 'fortran_order': False, 'shape': (100000000,), }"),
        )
        zf.writestr("actions.npy", npy_bytes(np.array([0])))
    files["demos_member_shorter_than_header.npz"] = zbuf.getvalue()
    # grid maps
    files["map_valid_chain.txt"] = b"S...G\n"
    files["map_non_utf8.txt"] = b"S..\xe9G\n"
    files["map_ragged_rows.txt"] = b"S...\n..G\n"
    files["map_bad_character.txt"] = b"S.*.G\n"
    files["map_only_walls.txt"] = b"###\n###\n"
    files["map_empty.txt"] = b"\n\n"
    files["map_binary.txt"] = bytes(range(256))
    for name, data in files.items():
        (HERE / name).write_bytes(data)


if __name__ == "__main__":
    main()
