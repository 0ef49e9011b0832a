"""The cookbook runs: every recipe script exits 0 and prints what its page says it printed.

Each recipe is a pair: ``examples/cookbook/NN_name.py`` (a seeded, deterministic check that exits
non-zero when the recipe's claim fails) and ``docs/cookbook/NN-name.md`` (the same name with ``-``
for ``_``), whose code is a ``literalinclude`` of the script and whose ``## Output`` section holds,
in one ```` ```text ```` block, the script's standard output pasted verbatim. Recipes are found by
globbing, so a new script (``08b_…``, ``11_…``) is picked up without editing this file.

The tests:

* ``test_every_recipe_has_its_page`` (fast): every script has its page, the page includes that
  script, and the page has an ``## Output`` block (or the opt-out marker below);
* ``test_recipe_runs_and_prints_its_page`` (``slow``: the set takes a few minutes on 2 cores): runs
  the script from the repository root in a fresh interpreter (one BLAS/OpenMP/torch thread, the
  budget the page shows), asserts exit status 0 and, unless the page opts out, that its standard
  output equals the page's ``## Output`` block (trailing whitespace of each line and blank lines at
  either end ignored), so the numbers on a page are the ones the script prints.

**Opting out of the comparison.** A page whose output cannot be reproduced byte for byte (e.g.
torch results that differ across thread counts or platforms) puts this marker on a line of its
own, with the reason after the colon::

    <!-- cookbook: output not compared: torch's float32 reductions differ across CPUs -->

The script still has to exit 0 (its own checks still run); only the text comparison is skipped.
A marker with no reason is refused.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPTS = sorted((ROOT / "examples" / "cookbook").glob("[0-9]*.py"))
PAGES = ROOT / "docs" / "cookbook"
#: Seconds one recipe may take in CI (its budget is ~20 s on one idle core; CI machines are shared).
TIMEOUT_S = 300
OPT_OUT = re.compile(r"^<!--\s*cookbook:\s*output not compared:(?P<reason>.*?)-->\s*$", re.M)
OUTPUT = re.compile(r"^## Output\s*\n(?:.*\n)*?```text\n(?P<body>(?:.*\n)*?)```\s*$", re.M)


def page_of(script: Path) -> Path:
    """``examples/cookbook/08b_learn_reward.py`` -> ``docs/cookbook/08b-learn-reward.md``."""
    return PAGES / (script.stem.replace("_", "-") + ".md")


def opt_out_reason(text: str) -> str | None:
    """The stated reason of the page's opt-out marker, or None when it has none."""
    m = OPT_OUT.search(text)
    if m is None:
        return None
    reason = m.group("reason").strip()
    if not reason:
        raise AssertionError("the cookbook opt-out marker needs a reason after the colon")
    return reason


def pasted_output(text: str) -> str | None:
    """The ```text block of the page's ``## Output`` section, or None."""
    m = OUTPUT.search(text)
    return None if m is None else m.group("body")


def normalized(text: str) -> str:
    return "\n".join(line.rstrip() for line in text.strip("\n").splitlines())


def test_the_cookbook_exists() -> None:
    assert len(SCRIPTS) >= 12, [s.name for s in SCRIPTS]


def test_output_block_parser() -> None:
    page = "# T\n\n## Output\n\nIt printed:\n\n```text\na = 1\n  b\n```\n\n## Next\n"
    assert pasted_output(page) == "a = 1\n  b\n"
    assert pasted_output("## Code\n```text\nx\n```\n") is None
    assert opt_out_reason("<!-- cookbook: output not compared: torch threads -->\n") == (
        "torch threads"
    )
    with pytest.raises(AssertionError, match="needs a reason"):
        opt_out_reason("<!-- cookbook: output not compared: -->\n")
    assert normalized("\n x  \ny\n\n") == " x\ny"


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_every_recipe_has_its_page(script: Path) -> None:
    page = page_of(script)
    assert page.is_file(), f"{script.name} has no page {page.relative_to(ROOT)}"
    text = page.read_text(encoding="utf-8")
    assert f"```{{literalinclude}} ../../examples/cookbook/{script.name}" in text, page.name
    assert opt_out_reason(text) is not None or pasted_output(text) is not None, (
        f"{page.name}: no '## Output' section with a ```text block"
    )


@pytest.mark.slow
@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_recipe_runs_and_prints_its_page(script: Path) -> None:
    env = {
        **os.environ,
        "PYTHONPATH": str(ROOT),  # this checkout's rewardlab, in the script and its workers
        "OMP_NUM_THREADS": "1",
        "OPENBLAS_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
        "PYTHONHASHSEED": "0",
    }
    env.pop("RAY_ADDRESS", None)  # recipe 13 starts its own local Ray instance
    proc = subprocess.run(
        [sys.executable, str(script.relative_to(ROOT))],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        check=False,
    )
    assert proc.returncode == 0, f"{script.name} exited {proc.returncode}:\n{proc.stderr[-4000:]}"
    text = page_of(script).read_text(encoding="utf-8")
    if opt_out_reason(text) is not None:
        return
    pasted = pasted_output(text)
    assert pasted is not None
    assert normalized(proc.stdout) == normalized(pasted), (
        f"{script.name} printed something else than its page shows; paste the new output into "
        f"{page_of(script).relative_to(ROOT)}:\n{proc.stdout}"
    )
