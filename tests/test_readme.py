"""Every fenced block of README.md and of the docs pages (``docs/**/*.md``), and every
``examples/*.py``, runs as written.

How the blocks of README.md and ``docs/**/*.md`` are tested (read this before adding one):

* A fenced ````` ```python ````` block runs as a script (``__name__ == "__main__"``) in a fresh,
  empty temporary directory: it must not depend on the working directory. A block that needs a
  file writes it, or names files relative to a spec or a base directory it creates.
* A ````` ```bash ````` block holds ``rewardlab ...`` or ``python -m rewardlab ...`` commands (one
  per line; ``#`` comments and ``\\`` continuations allowed). They run in order, in one temporary
  directory holding a copy of the repository's ``examples/`` (as in a clone's root), with
  ``rewardlab`` run as ``python -m rewardlab`` by the interpreter under test. Each command must
  exit 0; a command whose documented exit code is another one says so in a trailing comment,
  ``# exit 1``.
* A ````` ```toml ````` block must parse (``tomllib``); ``yaml`` blocks must parse with PyYAML.
* Other fences (``text``, none) are not run.
* Markers are HTML comments on the lines directly above the fence (any number of them, in any
  order): ``<!-- no-run -->`` shows a block that must never run here (``pip install``, the CI
  command, a Ray cluster address) — the test still checks that it is not empty;
  ``<!-- slow -->`` marks the block's test ``slow`` (it trains agents for more than a few
  seconds).

``examples/*.py`` run the same way as Python blocks; those named in ``SLOW_EXAMPLES`` are slow.
Blocks are found by parsing the markdown, so blocks added to any section or any new page are
picked up without touching this file; each test's id is ``FILE:LINE-LANG`` (``README.md:41-python``,
``docs/shaping.md:12-python``). MyST directive fences (```` ```{literalinclude} ````,
```` ```{eval-rst} ````) are read with the directive as their language and are not run; their
body may be empty (```` ```{rewardlab-cli} ````).
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
#: README.md and every docs page (the built site under docs/_build is not a page).
PAGES = [README, *sorted(p for p in DOCS.rglob("*.md") if "_build" not in p.parts)]
TIMEOUT_S = 600
SLOW_EXAMPLES = {"irl_frozenlake.py"}

_FENCE = re.compile(r"^(`{3,}|~{3,})\s*(\{[\w:-]+\}|[\w+-]*)")
_MARKER = re.compile(r"^<!--\s*([\w-]+)(?::\s*(.*?))?\s*-->$")
_EXIT = re.compile(r"#\s*exit\s+(\d+)\b")


@dataclass(frozen=True)
class Block:
    """One fenced block: its language, first line (1-based, the fence), code, markers and file."""

    lang: str
    line: int
    code: str
    markers: frozenset[str]
    source: str = "README.md"

    @property
    def id(self) -> str:
        return f"{self.source}:{self.line}-{self.lang or 'text'}"


def parse_blocks(text: str, source: str = "README.md") -> list[Block]:
    """The fenced blocks of a markdown text, with the HTML-comment markers just above each.

    ``source`` names the file (relative to the repository root) in test ids and errors.
    """
    lines = text.splitlines()
    blocks: list[Block] = []
    i = 0
    while i < len(lines):
        m = _FENCE.match(lines[i].strip())
        if m is None:
            i += 1
            continue
        fence, lang = m.group(1), m.group(2).lower()
        markers: set[str] = set()
        j = i - 1
        while j >= 0 and (mk := _MARKER.match(lines[j].strip())) is not None:
            markers.add(mk.group(1))
            j -= 1
        end = i + 1
        while end < len(lines) and not lines[end].strip().startswith(fence):
            end += 1
        if end == len(lines):
            raise AssertionError(f"{source}:{i + 1}: fenced block never closed")
        code = "\n".join(lines[i + 1 : end]) + "\n"
        blocks.append(Block(lang, i + 1, code, frozenset(markers), source))
        i = end + 1
    return blocks


def _rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


BLOCKS = [b for page in PAGES for b in parse_blocks(page.read_text(encoding="utf-8"), _rel(page))]


def _params(langs: tuple[str, ...]) -> list[object]:
    out = []
    for b in BLOCKS:
        if b.lang not in langs or "no-run" in b.markers:
            continue
        marks = [pytest.mark.slow] if "slow" in b.markers else []
        out.append(pytest.param(b, id=b.id, marks=marks))
    return out


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env.setdefault("MPLBACKEND", "Agg")
    return env


def _run(argv: list[str], cwd: Path, where: str) -> subprocess.CompletedProcess[str]:
    try:
        return subprocess.run(
            argv, cwd=cwd, env=_env(), capture_output=True, text=True, timeout=TIMEOUT_S
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"{where}: did not finish in {TIMEOUT_S} s: {shlex.join(argv)}")


def _run_script(path: Path, cwd: Path, where: str) -> None:
    out = _run([sys.executable, str(path)], cwd, where)
    assert out.returncode == 0, f"{where} failed (exit {out.returncode}):\n{out.stderr[-4000:]}"


def shell_commands(code: str) -> list[tuple[list[str], int]]:
    """``(argv, expected exit code)`` per command of a bash block (``rewardlab`` → ``-m``)."""
    commands = []
    for logical in code.replace("\\\n", " ").splitlines():
        m = _EXIT.search(logical)
        expected = int(m.group(1)) if m else 0
        tokens = shlex.split(logical, comments=True)
        if not tokens:
            continue
        if tokens[0] == "rewardlab":
            argv = [sys.executable, "-m", "rewardlab", *tokens[1:]]
        elif tokens[0] in ("python", "python3") and tokens[1:3] == ["-m", "rewardlab"]:
            argv = [sys.executable, *tokens[1:]]
        else:
            raise AssertionError(
                f"a bash block runs only rewardlab commands, got {logical.strip()!r}; "
                "mark the block <!-- no-run --> if it must not run (see tests/test_readme.py)"
            )
        commands.append((argv, expected))
    return commands


def test_readme_and_docs_have_blocks_of_each_kind() -> None:
    langs = {b.lang for b in BLOCKS}
    assert {"python", "bash", "toml"} <= langs
    assert {"python", "bash"} <= {b.lang for b in BLOCKS if b.source == "README.md"}
    empty = [b.id for b in BLOCKS if not b.code.strip() and not b.lang.startswith("{")]
    assert empty == []


def test_readme_test_command_runs_the_tests_and_builds_the_docs() -> None:
    # .ci/run runs, verbatim, the bash block between these markers (read the same way here)
    text = README.read_text(encoding="utf-8")
    assert text.count("<!-- test-command -->") == 1 and text.count("<!-- /test-command -->") == 1
    inner = text.split("<!-- test-command -->")[1].split("<!-- /test-command -->")[0]
    (block,) = parse_blocks(inner)
    assert block.lang == "bash" and "no-run" in block.markers
    for step in ('-e ".[test,docs]"', "python -m pytest", "ruff check .", "mypy",
                 "sphinx-build -W --keep-going -b html docs docs/_build/html"):  # fmt: skip
        assert step in block.code, step


def test_readme_links_to_docs_pages_that_exist() -> None:
    links = re.findall(r"\]\((docs/[^)#\s]+)(?:#[^)]*)?\)", README.read_text(encoding="utf-8"))
    assert len(links) >= 10, links  # the feature table links a page per row
    missing = sorted({link for link in links if not (ROOT / link).is_file()})
    assert missing == []


def test_parser_reads_markers_and_fences() -> None:
    text = "x\n<!-- slow -->\n<!-- no-run -->\n```python\nprint(1)\n```\n\n````bash\nls\n````\n"
    a, b = parse_blocks(text)
    assert (a.lang, a.line, a.code, a.markers) == (
        "python", 4, "print(1)\n", frozenset({"slow", "no-run"})
    )  # fmt: skip
    assert (b.lang, b.line, b.code, b.markers) == ("bash", 8, "ls\n", frozenset())
    (c,) = parse_blocks("```{toctree}\n:glob:\n```\n", "docs/index.md")
    assert (c.lang, c.code, c.id) == ("{toctree}", ":glob:\n", "docs/index.md:1-{toctree}")
    assert shell_commands("rewardlab verify A \\\n  --json  # exit 1\n\n") == [
        ([sys.executable, "-m", "rewardlab", "verify", "A", "--json"], 1)
    ]
    with pytest.raises(AssertionError, match="no-run"):
        shell_commands("pip install rewardlab\n")


@pytest.mark.parametrize("block", _params(("python", "py")))
def test_python_block_runs_in_an_empty_directory(block: Block, tmp_path: Path) -> None:
    script = tmp_path / "readme_block.py"
    script.write_text(block.code, encoding="utf-8")
    work = tmp_path / "cwd"
    work.mkdir()
    _run_script(script, work, block.id)


@pytest.mark.parametrize("block", _params(("bash", "sh", "shell", "console")))
def test_bash_block_runs_from_a_clone_root(block: Block, tmp_path: Path) -> None:
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    commands = shell_commands(block.code)
    assert commands, f"{block.id}: no command in the block"
    for argv, expected in commands:
        out = _run(argv, tmp_path, block.id)
        assert out.returncode == expected, (
            f"{block.id}: {shlex.join(argv[2:])} exited {out.returncode}, documented "
            f"{expected}:\n{out.stderr[-4000:]}"
        )


@pytest.mark.parametrize("block", _params(("toml", "yaml", "yml")))
def test_config_block_parses(block: Block) -> None:
    if block.lang == "toml":
        assert tomllib.loads(block.code)
    else:
        import yaml  # the test extra has PyYAML

        assert yaml.safe_load(block.code) is not None


@pytest.mark.parametrize(
    "script",
    [
        pytest.param(p, id=p.name, marks=[pytest.mark.slow] if p.name in SLOW_EXAMPLES else [])
        for p in sorted((ROOT / "examples").glob("*.py"))
    ],
)
def test_example_script_runs_in_an_empty_directory(script: Path, tmp_path: Path) -> None:
    _run_script(script, tmp_path, f"examples/{script.name}")
