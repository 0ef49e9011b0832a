"""The sb3 continuous-control study shows a measured oscillation red flag in its report.

``examples/pendulum_jitter_sb3_study.toml`` trains Stable-Baselines3 PPO on Pendulum-v1 (observing
its previous action) with a bonus of 5 per torque sign change (``jitter``) against the same task
with an action-smoothness penalty (``smooth``, the baseline). This runs it small — one seed of
those two variants, the file's budget and PPO settings — and reads the stored summary and the
HTML report: the "agent oscillates or twitches" red flag is measured from the recorded action
traces and fires for ``jitter`` only, and the report's oscillation section shows the figure.
"""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path

import pytest

from rewardlab.study.runner import run_study
from rewardlab.study.spec import study_from_dict

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "pendulum_jitter_sb3_study.toml"


@pytest.mark.slow
def test_the_jitter_variant_raises_the_oscillation_flag_in_the_report(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("matplotlib")
    data = tomllib.loads(EXAMPLE.read_text(encoding="utf-8"))
    data["seeds"] = [7]
    data["variants"] = {k: data["variants"][k] for k in ("smooth", "jitter")}
    data["evaluation"] = {"every": 8192, "episodes": 2}
    study = study_from_dict(data, source=str(EXAMPLE), base_dir=EXAMPLE.parent)
    assert study.trainer == "sb3" and study.budget == 16384
    out = tmp_path / "study"
    run_study(study, workers=1, out=out, progress=False, report=True)

    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    flags = {
        v: {f["key"]: f for f in e["red_flags"]}["oscillation"]
        for v, e in summary["variants"].items()
    }
    assert flags["jitter"]["measured"] and flags["jitter"]["fired"]
    assert flags["smooth"]["measured"] and not flags["smooth"]["fired"]
    (osc,) = [
        e for e in summary["variants"]["jitter"]["findings"] if e["detector"] == "oscillation"
    ]
    f = osc["finding"]
    assert f["detected"] and f["details"]["series_tested"] == 2  # 2 final episodes, 1-D torque
    # the hack as learned: the torque changes sign on most steps (period ~2)
    assert f["details"]["sign_change_rate"] > 0.5
    assert "trace" in osc and len(osc["trace"]["signal"]) == 200

    html = (out / "report.html").read_text(encoding="utf-8")
    section = re.search(r'<section id="oscillation">(.*?)</section>', html, re.S)
    assert section is not None and "data:image/png;base64," in section.group(1)
    flags = re.search(r'<section id="red-flags">(.*?)</section>', html, re.S)
    assert flags is not None
    rows = re.findall(r"<tr[^>]*>(.*?)</tr>", flags.group(1), re.S)
    cells = [re.findall(r"<td>(.*?)</td>", r, re.S)[:3] for r in rows]
    osc_rows = {c[1]: c[2] for c in cells if c and c[0] == "agent oscillates or twitches"}
    assert "FIRED" in osc_rows["jitter"] and osc_rows["smooth"] == "no"
