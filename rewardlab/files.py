"""Reading the files a user hands rewardlab: bounded, decoded strictly, never unpickled.

Every reward, study and map file and every ``.npy`` / ``.npz`` array file that rewardlab reads goes
through this module, so that a bad file fails the same way everywhere: early, with a
:class:`~rewardlab.errors.ConfigError` on one line that names the file, where in it the problem
is (key path, line, array member), the bad value and the fix. Work is bounded before it is done:

* a text file is refused when it is larger than :data:`MAX_TEXT_BYTES` (checked with ``stat``,
  before reading) or not UTF-8 (the message gives the byte offset and line);
* a parsed TOML or YAML document is refused when nested deeper than :data:`MAX_NESTING_DEPTH` or
  holding more than :data:`MAX_CONFIG_VALUES` values, or holding anything but strings, numbers
  (64-bit integers), booleans, lists and tables. YAML aliases count as what they expand to, in
  size and in depth, on the event stream *before* any Python object is built, so an alias bomb
  ("billion laughs") is refused without expanding; a recursive alias is refused; a key given
  twice in one mapping is an error, not last-one-wins;
* an array file is read with ``allow_pickle=False`` (rewardlab never unpickles: a pickle can run
  code) after its header is checked: object, structured, string or complex dtypes are refused, a
  declared shape of more than :data:`MAX_ARRAY_ELEMENTS` elements is refused before anything is
  allocated, a file shorter than its header declares is reported as truncated, and NaN or ±inf
  values are refused. The content decides what a file is, not its suffix: an ``.npy`` that is a
  zip archive, an ``.npz`` that is text or a raw pickle each get their own message.

Example:
    >>> import numpy as np, tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> np.save(d / "phi.npy", np.array([0.0, -1.0]))
    >>> load_npy(d / "phi.npy", "--potential").tolist()
    [0.0, -1.0]
    >>> np.save(d / "obj.npy", np.array([{}], dtype=object), allow_pickle=True)
    >>> try:
    ...     load_npy(d / "obj.npy", "--potential")
    ... except ConfigError as exc:
    ...     print("never unpickles" in str(exc))
    True
"""

from __future__ import annotations

import json
import math
import re
import zipfile
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from rewardlab.errors import ConfigError, require_extra

__all__ = [
    "MAX_ARRAY_ELEMENTS",
    "MAX_CONFIG_VALUES",
    "MAX_NESTING_DEPTH",
    "MAX_NPZ_MEMBERS",
    "MAX_TEXT_BYTES",
    "check_config_tree",
    "key_path",
    "load_array_file",
    "load_npy",
    "load_npz",
    "one_line",
    "parse_toml",
    "parse_yaml",
    "read_text_file",
    "show_value",
]

MAX_TEXT_BYTES = 1 << 20
"""Largest reward, study or map file read (1 MiB); bigger tables belong in a ``.npy`` file."""
MAX_NESTING_DEPTH = 32
"""Deepest nesting of tables and arrays in a reward or study file."""
MAX_CONFIG_VALUES = 1_000_000
"""Most values (scalars, arrays and tables, YAML aliases counted expanded) in one parsed file."""
MAX_ARRAY_ELEMENTS = 100_000_000
"""Most elements of one array in an ``.npy`` / ``.npz`` file (10⁸: 800 MB of float64)."""
MAX_NPZ_MEMBERS = 64
"""Most arrays in one ``.npz`` archive."""

NUMERIC_KINDS = "biuf"
"""dtype kinds accepted by default: bool, signed and unsigned integers, floats."""

_NPY_MAGIC = b"\x93NUMPY"
_ZIP_MAGICS = (b"PK\x03\x04", b"PK\x05\x06")
_NPY_FIX = "Save a numeric array instead: np.save(path, np.asarray(x, dtype=float))"


# --------------------------------------------------------------------------------------- text ---


def read_text_file(path: str | Path, what: str, *, max_bytes: int = MAX_TEXT_BYTES) -> str:
    """The UTF-8 text of ``path``, refused when missing, larger than ``max_bytes`` or not UTF-8.

    ``what`` names the file's role in messages (``"reward file"``, ``"--env map"``). A leading
    byte-order mark is dropped.
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: no such {what} (or not a regular file).")
    size = p.stat().st_size
    if size > max_bytes:
        raise ConfigError(
            f"{p}: the {what} is {size} bytes, more than the limit of {max_bytes} bytes; a file "
            "this large is not a config. Put large tables in a .npy file and name it instead."
        )
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read the {what}: {exc.strerror or exc}.") from exc
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise ConfigError(
            f"{p}: the {what} is not UTF-8: byte {data[exc.start : exc.start + 1]!r} at offset "
            f"{exc.start} (line {line}) cannot be decoded. Save the file as UTF-8."
        ) from None
    return text.removeprefix("\ufeff")


_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def key_path(prefix: str, key: object) -> str:
    """``prefix.key`` as TOML writes a dotted key: a key that is not bare is quoted and escaped.

    Example:
        >>> key_path("terms", "task"), key_path("terms", "a b"), key_path("", "x\x1e")
        ('terms.task', 'terms."a b"', '"x\\\\u001e"')
    """
    text = str(key)
    label = text if _BARE_KEY.match(text) else json.dumps(text)
    return f"{prefix}.{label}" if prefix else label


def show_value(value: object, limit: int = 60) -> str:
    """``repr(value)`` shortened to ``limit`` characters, for a one-line error message.

    Example:
        >>> show_value("x" * 100, limit=12)
        "'xxxxxx...x'"
    """
    try:
        text = repr(value)
    except ValueError:  # an int too long to print
        return f"<a {type(value).__name__} too long to print>"
    return text if len(text) <= limit else f"{text[: limit - 5]}...{text[-2:]}"


def one_line(text: object) -> str:
    """``str(text)`` with its white space (newlines too) folded to single spaces."""
    return " ".join(str(text).split())


def parse_toml(text: str, source: str) -> dict[str, Any]:
    """Parse TOML ``text`` (from ``source``) and check it against the limits of this module."""
    import tomllib

    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML: {one_line(exc)}.") from exc
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        raise ConfigError(
            f"{source}: a value cannot be read: {one_line(exc)[:160]}. Write a shorter number."
        ) from exc
    except RecursionError:
        raise ConfigError(
            f"{source}: arrays or tables nested too deeply to parse (the limit is "
            f"{MAX_NESTING_DEPTH} levels); flatten the file."
        ) from None
    check_config_tree(data, source)
    return data


def parse_yaml(text: str, source: str) -> Any:
    """Parse YAML ``text`` safely (needs PyYAML) and check it against the limits of this module.

    The event stream is checked first, in one pass and without building anything: nesting deeper
    than :data:`MAX_NESTING_DEPTH`, more than :data:`MAX_CONFIG_VALUES` values (an alias counts
    as the size of what it names, so an alias bomb is refused before it expands), a recursive
    alias and a key given twice in one mapping are refused. Only then is the document built, by
    a safe loader (``yaml.CSafeLoader`` when PyYAML has libyaml, else ``yaml.SafeLoader``: no
    Python objects, ever).
    """
    yaml: Any = require_extra("yaml", "yaml", "loading YAML files")
    base = getattr(yaml, "CSafeLoader", None) or yaml.SafeLoader
    try:
        _check_yaml_events(yaml.parse(text, Loader=base), source, yaml)
        loader = _strict_safe_loader(yaml, base)(text)
        loader.source = source
        try:
            data = loader.get_single_data()
        finally:
            loader.dispose()
        check_config_tree(data, source)
        return data
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        parts = [str(x) for x in (exc.context, exc.problem) if x]
        problem = ", ".join(parts) or "malformed document"
        raise ConfigError(f"{source}: not valid YAML{where}: {one_line(problem)}.") from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f"{source}: not valid YAML: {one_line(exc)}.") from exc
    except RecursionError:
        raise ConfigError(
            f"{source}: YAML nested too deeply to parse (the limit is {MAX_NESTING_DEPTH} "
            "levels); flatten the file."
        ) from None


def _strict_safe_loader(yaml: Any, base: type) -> type:
    """A safe loader whose mappings refuse duplicate keys instead of keeping the last."""
    merge_tag = "tag:yaml.org,2002:merge"

    class StrictSafeLoader(base):
        source = "<yaml>"

        def construct_mapping(self, node: Any, deep: bool = False) -> Any:
            if isinstance(node, yaml.MappingNode):
                seen: dict[Any, int] = {}
                for key_node, _ in node.value:
                    if key_node.tag == merge_tag:
                        continue
                    key = self.construct_object(key_node, deep=True)
                    line = key_node.start_mark.line + 1
                    try:
                        first = seen.get(key)
                    except TypeError:  # unhashable: the base class reports it
                        continue
                    if first is not None:
                        raise ConfigError(
                            f"{self.source}: line {line}: key {show_value(key)} is given twice in "
                            f"one mapping (first on line {first}); YAML would keep only the last. "
                            "Delete or rename one of them."
                        )
                    seen[key] = line
            return super().construct_mapping(node, deep=deep)

        def construct_object(self, node: Any, deep: bool = False) -> Any:
            try:
                return super().construct_object(node, deep=deep)
            except ConfigError:
                raise
            except (ValueError, TypeError, OverflowError) as exc:  # !!int abc, 2020-13-45, ...
                value = node.value if isinstance(node, yaml.ScalarNode) else node.tag
                raise ConfigError(
                    f"{self.source}: line {node.start_mark.line + 1}: cannot read "
                    f"{show_value(value)} as {node.tag.rsplit(':', 1)[-1]}: {one_line(exc)[:120]}."
                ) from exc

    return StrictSafeLoader


class _Frame:
    """An open YAML sequence or mapping while its events stream past."""

    __slots__ = (
        "anchor", "expect_key", "height", "is_map", "key", "keys", "line", "n_children", "path",
        "size",
    )  # fmt: skip

    def __init__(self, is_map: bool, path: str, anchor: str | None, line: int) -> None:
        self.is_map = is_map
        self.path = path
        self.anchor = anchor
        self.line = line
        self.size = 1
        self.height = 1  # levels of nesting in this value, itself included, aliases expanded
        self.n_children = 0
        self.expect_key = is_map  # mappings alternate key, value, key, value, ...
        self.key: str | None = None  # the key whose value comes next (mappings)
        self.keys: dict[str, int] = {}


def _check_yaml_events(events: Any, source: str, yaml: Any) -> None:
    """Depth, expanded size, recursive aliases and duplicate keys, from the event stream."""
    stack: list[_Frame] = []
    resolver = yaml.resolver.Resolver()
    sizes: dict[str, int] = {}
    heights: dict[str, int] = {}
    open_anchors: set[str] = set()

    def line_of(event: Any) -> int:
        return event.start_mark.line + 1 if event.start_mark is not None else 0

    def child_path() -> str:
        top = stack[-1]
        if not top.is_map:
            return f"{top.path}[{top.n_children}]"
        label = top.key if top.key is not None else "?"
        return key_path(top.path, label)

    def add(size: int, path: str, line: int, height: int = 0) -> None:
        if size > MAX_CONFIG_VALUES:
            raise ConfigError(
                f"{source}: {path or '<root>'} (line {line}) expands to {size} values, more than "
                f"the limit of {MAX_CONFIG_VALUES} (YAML aliases counted expanded); refused "
                "before expanding. Put large tables in a .npy file and name it instead."
            )
        if not stack:
            return
        top = stack[-1]
        top.size += size
        top.height = max(top.height, height + 1)
        if top.size > MAX_CONFIG_VALUES:
            add(top.size, top.path, top.line)
        if top.is_map:
            top.key = "?" if top.expect_key else None  # a complex key just ended, or a value
            top.expect_key = not top.expect_key
        top.n_children += 1

    for event in events:
        if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            if len(stack) >= MAX_NESTING_DEPTH:
                raise ConfigError(
                    f"{source}: {child_path()} (line {line_of(event)}): nested more than "
                    f"{MAX_NESTING_DEPTH} levels deep; flatten the file."
                )
            path = child_path() if stack else ""
            frame = _Frame(isinstance(event, yaml.MappingStartEvent), path, event.anchor, 0)
            frame.line = line_of(event)
            if event.anchor is not None:
                open_anchors.add(event.anchor)
            stack.append(frame)
        elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            frame = stack.pop()
            if frame.anchor is not None:
                open_anchors.discard(frame.anchor)
                sizes[frame.anchor] = frame.size
                heights[frame.anchor] = frame.height
            add(frame.size, frame.path, frame.line, frame.height)
        elif isinstance(event, (yaml.ScalarEvent, yaml.AliasEvent)):
            top = stack[-1] if stack else None
            if isinstance(event, yaml.AliasEvent):
                if event.anchor in open_anchors:
                    path = child_path() if stack else "<root>"
                    raise ConfigError(
                        f"{source}: {path} (line {line_of(event)}): a recursive YAML alias "
                        f"*{event.anchor} (a value that contains itself); write the value out "
                        "instead."
                    )
                size = sizes.get(event.anchor, 1)
                height = heights.get(event.anchor, 0)
                if len(stack) + height > MAX_NESTING_DEPTH:
                    path = child_path() if stack else "<root>"
                    raise ConfigError(
                        f"{source}: {path} (line {line_of(event)}): the alias *{event.anchor} "
                        f"nests {len(stack) + height} levels deep once expanded, more than "
                        f"{MAX_NESTING_DEPTH}; flatten the file."
                    )
            else:
                size, height = 1, 0
                if event.anchor is not None:
                    sizes[event.anchor] = 1
            if top is not None and top.is_map and top.expect_key:
                # a key: check it is new in this mapping, then wait for its value
                label = event.value if isinstance(event, yaml.ScalarEvent) else f"*{event.anchor}"
                if isinstance(event, yaml.ScalarEvent) and label != "<<":
                    tag = event.tag
                    if tag in (None, "!"):
                        tag = resolver.resolve(yaml.ScalarNode, event.value, event.implicit)
                    ident = f"{tag} {label}"  # 1 and "1" are different keys
                    if ident in top.keys:
                        path = key_path(top.path, label)
                        raise ConfigError(
                            f"{source}: {path}: key {label!r} is given twice in one mapping "
                            f"(line {top.keys[ident]} and line {line_of(event)}); YAML would "
                            "keep only the last. Delete or rename one of them."
                        )
                    top.keys[ident] = line_of(event)
                top.size += size
                top.key = label
                top.expect_key = False
                continue
            add(size, child_path() if stack else "", line_of(event), height)


def check_config_tree(data: Any, source: str) -> None:
    """Refuse parsed config data nested deeper than :data:`MAX_NESTING_DEPTH`, too large, or
    holding anything but strings, numbers, booleans, lists and tables (no dates, sets, bytes).

    Walks iteratively (no recursion), so any depth that the parser produced is safe to check.
    """
    stack: list[tuple[Any, str, int]] = [(data, "", 0)]
    count = 0
    seen: set[int] = set()
    while stack:
        value, path, depth = stack.pop()
        count += 1
        if count > MAX_CONFIG_VALUES:
            raise ConfigError(
                f"{source}: holds more than {MAX_CONFIG_VALUES} values; put large tables in a "
                ".npy file and name it instead."
            )
        if not isinstance(value, (Mapping, list, tuple)):
            if isinstance(value, int) and not -(2**63) <= value < 2**64:
                raise ConfigError(
                    f"{source}: {path or '<root>'}: an integer of {value.bit_length()} bits; "
                    "rewardlab files hold 64-bit integers. Use a smaller number or a float."
                )
            if value is not None and not isinstance(value, (str, int, float, bool)):
                raise ConfigError(
                    f"{source}: {path or '<root>'}: a {type(value).__name__} value "
                    f"({show_value(value)}); rewardlab files hold only strings, numbers, booleans, "
                    "lists and tables. Quote it to make it a string."
                )
            continue
        if depth >= MAX_NESTING_DEPTH:
            raise ConfigError(
                f"{source}: {path or '<root>'}: nested more than {MAX_NESTING_DEPTH} levels "
                "deep; flatten the file."
            )
        if id(value) in seen:  # a shared object (only from YAML aliases, already bounded)
            continue
        seen.add(id(value))
        if isinstance(value, Mapping):
            for k, v in value.items():
                if not isinstance(k, (str, int, float, bool)) and k is not None:
                    raise ConfigError(
                        f"{source}: {path or '<root>'}: a key of type {type(k).__name__} "
                        f"({show_value(k)}); keys are strings or numbers."
                    )
                stack.append((v, key_path(path, k), depth + 1))
        else:
            for i, v in enumerate(value):
                stack.append((v, f"{path}[{i}]", depth + 1))


# ------------------------------------------------------------------------------------- arrays ---


def _describe_start(head: bytes) -> str:
    if head.startswith(_NPY_MAGIC):
        return "an .npy array"
    if head.startswith(_ZIP_MAGICS):
        return "a zip archive (an .npz)"
    if head[:1] == b"\x80":
        return "a Python pickle"
    if not head:
        return "empty"
    try:
        head.decode("utf-8")
    except UnicodeDecodeError:
        return f"binary data starting {head[:8]!r}"
    return f"text starting {head[:16].decode('utf-8', 'replace')!r}"


def _check_header(
    shape: tuple[int, ...], dtype: np.dtype[Any], where: str, kinds: str, max_elements: int
) -> int:
    """Refuse a declared dtype or shape before reading; return the number of data bytes."""
    if dtype.hasobject:
        raise ConfigError(
            f"{where}: holds Python objects (dtype object) and cannot be read without unpickling; "
            "rewardlab reads arrays with allow_pickle=False and never unpickles (a pickle can "
            f"run code). {_NPY_FIX}."
        )
    if dtype.fields is not None or dtype.subdtype is not None:
        raise ConfigError(
            f"{where}: has a structured dtype {dtype}; expected a plain numeric array. {_NPY_FIX}."
        )
    if dtype.kind not in kinds:
        raise ConfigError(
            f"{where}: has dtype {dtype} (kind {dtype.kind!r}); expected bool, integer or float "
            f"values. {_NPY_FIX}."
        )
    n = math.prod(int(d) for d in shape)
    if n > max_elements:
        raise ConfigError(
            f"{where}: declares shape {tuple(shape)} = {n} elements, more than the limit of "
            f"{max_elements}; refused before allocating. Is the header corrupt, or is this the "
            "wrong file?"
        )
    return n * dtype.itemsize


def _read_header(fp: IO[bytes], where: str) -> tuple[tuple[int, ...], bool, np.dtype[Any]]:
    fmt = np.lib.format
    try:
        version = fmt.read_magic(fp)
        if version == (1, 0):
            shape, fortran, dtype = fmt.read_array_header_1_0(fp)
        elif version == (2, 0):
            shape, fortran, dtype = fmt.read_array_header_2_0(fp)
        else:
            raise ConfigError(
                f"{where}: .npy format version {version} is not supported (only 1.0 and 2.0, "
                f"which np.save writes for numeric arrays). {_NPY_FIX}."
            )
    except ConfigError:
        raise
    except Exception as exc:  # numpy parses the header with ast/tokenize: many error types
        raise ConfigError(
            f"{where}: the .npy header is corrupt or truncated ({type(exc).__name__}: "
            f"{one_line(exc)[:120]}). {_NPY_FIX}."
        ) from exc
    return tuple(int(d) for d in shape), bool(fortran), np.dtype(dtype)


def _read_data(
    fp: IO[bytes],
    shape: tuple[int, ...],
    fortran: bool,
    dtype: np.dtype[Any],
    where: str,
    allow_nonfinite: bool,
    available: int,
) -> np.ndarray:
    n = math.prod(shape)
    nbytes = n * dtype.itemsize
    if available < nbytes:
        raise ConfigError(
            f"{where}: truncated: its header declares shape {shape} of {dtype} ({nbytes} bytes) "
            f"but only {max(available, 0)} bytes of data follow (an interrupted write?). Save it "
            "again."
        )
    try:
        buf = fp.read(nbytes)
    except (OSError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        raise ConfigError(f"{where}: cannot read the array data ({one_line(exc)}).") from exc
    if len(buf) < nbytes:
        raise ConfigError(
            f"{where}: truncated: its header declares shape {shape} of {dtype} ({nbytes} bytes) "
            f"but only {len(buf)} bytes of data follow (an interrupted write?). Save it again."
        )
    arr = np.frombuffer(buf, dtype=dtype, count=n)
    arr = arr.reshape(shape[::-1]).transpose() if fortran else arr.reshape(shape)
    arr = np.array(arr)  # writable, owns its memory, native byte order kept by dtype
    if not allow_nonfinite and arr.dtype.kind == "f" and arr.size:
        bad = ~np.isfinite(arr)
        if bad.any():
            first = tuple(int(i) for i in np.argwhere(bad)[0])
            raise ConfigError(
                f"{where}: holds {int(bad.sum())} non-finite value(s), the first "
                f"{float(arr[first])!r} at index {first}; replace NaN/inf with finite numbers."
            )
    return arr


def load_npy(
    path: str | Path,
    what: str,
    *,
    kinds: str = NUMERIC_KINDS,
    max_elements: int = MAX_ARRAY_ELEMENTS,
    allow_nonfinite: bool = False,
) -> np.ndarray:
    """The array of an ``.npy`` file, checked as described in the module docstring.

    Args:
        path: the file.
        what: its role, named first in messages (``"rewardlab verify: --potential"``).
        kinds: accepted dtype kinds (numpy ``dtype.kind`` letters; default bool/int/uint/float).
        max_elements: refuse a declared shape with more elements.
        allow_nonfinite: accept NaN and ±inf in float arrays.
    """
    p = Path(path)
    where = f"{what}: {p}"
    if not p.is_file():
        raise ConfigError(f"{where}: the file does not exist (or is not a regular file).")
    try:
        with p.open("rb") as fp:
            head = fp.read(16)
            if not head.startswith(_NPY_MAGIC):
                raise ConfigError(
                    f"{where}: not an .npy array file: it is {_describe_start(head)}. "
                    + (
                        "Load it as an .npz archive, or save one array with np.save."
                        if head.startswith(_ZIP_MAGICS)
                        else f"rewardlab never unpickles. {_NPY_FIX}."
                    )
                )
            fp.seek(0)
            shape, fortran, dtype = _read_header(fp, where)
            _check_header(shape, dtype, where, kinds, max_elements)
            available = p.stat().st_size - fp.tell()
            return _read_data(fp, shape, fortran, dtype, where, allow_nonfinite, available)
    except OSError as exc:
        raise ConfigError(f"{where}: cannot read the file: {exc.strerror or exc}.") from exc


def load_npz(
    path: str | Path,
    what: str,
    *,
    kinds: str = NUMERIC_KINDS,
    max_elements: int = MAX_ARRAY_ELEMENTS,
    allow_nonfinite: bool = False,
) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` archive by name (``np.savez`` keys), each checked as an ``.npy``.

    At most :data:`MAX_NPZ_MEMBERS` members; every member must be an ``.npy``; ``max_elements``
    bounds each member's declared shape and the elements of all members together.
    """
    p = Path(path)
    where = f"{what}: {p}"
    if not p.is_file():
        raise ConfigError(f"{where}: the file does not exist (or is not a regular file).")
    try:
        with p.open("rb") as fp:
            head = fp.read(16)
    except OSError as exc:
        raise ConfigError(f"{where}: cannot read the file: {exc.strerror or exc}.") from exc
    if not head.startswith(_ZIP_MAGICS):
        hint = (
            "It holds one array: load it as .npy, or write an archive with np.savez."
            if head.startswith(_NPY_MAGIC)
            else "Write it with np.savez(path, name=array, ...); rewardlab never unpickles."
        )
        raise ConfigError(f"{where}: not an .npz archive: it is {_describe_start(head)}. {hint}")
    out: dict[str, np.ndarray] = {}
    total = 0
    try:
        with zipfile.ZipFile(p) as zf:
            infos = zf.infolist()
            if len(infos) > MAX_NPZ_MEMBERS:
                raise ConfigError(
                    f"{where}: holds {len(infos)} members, more than the limit of "
                    f"{MAX_NPZ_MEMBERS}; is this an .npz written by np.savez?"
                )
            for info in infos:
                name = info.filename
                mwhere = f"{where}[{name.removesuffix('.npy')!r}]"
                if not name.endswith(".npy") or info.is_dir():
                    raise ConfigError(
                        f"{mwhere}: the archive member is not an .npy array; an .npz holds only "
                        "the .npy members that np.savez writes."
                    )
                key = name[: -len(".npy")]
                with zf.open(info) as member:
                    head = member.read(6)
                    if head != _NPY_MAGIC:
                        raise ConfigError(
                            f"{mwhere}: the member is {_describe_start(head)}, not an .npy array."
                        )
                with zf.open(info) as member:
                    shape, fortran, dtype = _read_header(member, mwhere)
                    available = info.file_size - member.tell()
                    _check_header(shape, dtype, mwhere, kinds, max_elements)
                    total += math.prod(shape)
                    if total > max_elements:
                        raise ConfigError(
                            f"{where}: its arrays hold more than {max_elements} elements "
                            "together; refused before allocating."
                        )
                    out[key] = _read_data(
                        member, shape, fortran, dtype, mwhere, allow_nonfinite, available
                    )
    except ConfigError:
        raise
    except (
        zipfile.BadZipFile,
        zipfile.LargeZipFile,
        zlib.error,
        OSError,
        EOFError,
        ValueError,
        NotImplementedError,
        RuntimeError,  # encrypted members
    ) as exc:
        raise ConfigError(
            f"{where}: a corrupt or unreadable .npz archive ({one_line(exc)}). Write it again "
            "with np.savez."
        ) from exc
    return out


def load_array_file(
    path: str | Path, what: str, **checks: Any
) -> np.ndarray | dict[str, np.ndarray]:
    """An ``.npy`` array or the arrays of an ``.npz`` archive, told apart by content.

    ``checks`` are :func:`load_npy`'s keyword arguments. Anything else (a pickle, text) is refused.
    """
    p = Path(path)
    try:
        with p.open("rb") as fp:
            head = fp.read(16)
    except OSError as exc:
        raise ConfigError(f"{what}: {p}: cannot read the file: {exc.strerror or exc}.") from exc
    if head.startswith(_ZIP_MAGICS):
        return load_npz(p, what, **checks)
    return load_npy(p, what, **checks)
