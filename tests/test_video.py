"""Videos of the agent: per-step values, the drawn panel, the size rule, study reports, the CLI."""

from __future__ import annotations

import base64
import io
import json
import re

import gymnasium as gym
import numpy as np
import pytest

import rewardlab as rl
from rewardlab.cli import main
from rewardlab.errors import RewardlabError
from rewardlab.study import EnvSpec, Study, run_study
from rewardlab.video import encode_rollout, make_render_env, record_episode
from rewardlab.video.frames import PANEL_WIDTH, compose_frame
from rewardlab.video.rollout import action_replay

PIL = pytest.importorskip("PIL")
from PIL import Image  # noqa: E402

LAKE4 = EnvSpec(id="FrozenLake-v1", kwargs={"map_name": "4x4", "is_slippery": False})
# 4x4 lake, not slippery: down, down, right, right, down, right reaches the goal in 6 steps
PATH = [1, 1, 2, 2, 1, 2]


def lake_reward():
    return rl.Reward(
        {"task": rl.terms.EnvReward(), "alive": rl.terms.AliveBonus(0.1)},
        weights={"alive": 2.0},
    )


def decode(data: bytes) -> list[Image.Image]:
    im = Image.open(io.BytesIO(data))
    frames = []
    for i in range(getattr(im, "n_frames", 1)):
        im.seek(i)
        frames.append(im.convert("RGB").copy())
    return frames


def test_recorded_values_are_the_pipelines_per_step_rewards():
    env, mode = make_render_env(LAKE4, "ansi")
    rollout, info = record_episode(
        env, lake_reward(), action_replay(PATH, env.action_space), seed=0, mode=mode, gamma=0.9
    )
    env.close()
    # by hand: alive pays 0.1 (weight 2) on every step that does not terminate, the env pays 1
    # on reaching the goal
    assert rollout.length == 6 and rollout.terminated and not rollout.truncated
    assert rollout.terms["alive"] == [0.1] * 5 + [0.0]
    assert rollout.terms["task"] == [0, 0, 0, 0, 0, 1.0]
    assert rollout.env_reward == [0, 0, 0, 0, 0, 1.0]
    assert np.allclose(rollout.proxy, [0.2] * 5 + [1.0])
    # the panel's weights: proxy_t = Σ_k w_k · term_k,t
    assert rollout.weights == {"task": 1.0, "alive": 2.0}
    weighted = [sum(w * rollout.terms[k][t] for k, w in rollout.weights.items()) for t in range(6)]
    assert np.allclose(rollout.proxy, weighted)
    assert rollout.actions == [float(a) for a in PATH]
    assert rollout.note is None
    # the same numbers as the study's own evaluation of this episode (same seed, same actions)
    from rewardlab.study import TrueMetric
    from rewardlab.study.trainers import evaluate_policy

    replay = action_replay(PATH, env.action_space)
    point = evaluate_policy(LAKE4, lake_reward(), replay, 1, 0, TrueMetric("env_reward"), 6, 0.9)
    assert point.proxy_return == pytest.approx(rollout.proxy_return)
    assert point.term_returns == pytest.approx({k: sum(v) for k, v in rollout.terms.items()})
    assert point.episode_length == rollout.length
    assert info["episode_reward_terms"] == pytest.approx({"task": 1.0, "alive": 0.5})
    # one text frame after the reset and one after each step, the agent's cell highlighted
    assert rollout.frame_steps == list(range(7)) and all(isinstance(f, str) for f in rollout.frames)
    assert "\x1b[41m" in rollout.frames[0]


def test_frames_carry_the_panel_and_its_values():
    env, mode = make_render_env(LAKE4, "ansi")
    rollout, _ = record_episode(
        env, lake_reward(), action_replay(PATH, env.action_space), seed=0, mode=mode
    )
    env.close()
    frames = [np.asarray(compose_frame(rollout, i)) for i in range(len(rollout.frames))]
    panel = [f[:, f.shape[1] - PANEL_WIDTH :] for f in frames]
    assert all((p < 250).any() for p in panel)  # text drawn in the panel
    # consecutive steps: the panels differ (step counter, returns, plot)
    assert not np.array_equal(panel[4], panel[5])

    # bars: none after the reset; the alive bar (green, positive) on steps 1-5; on the goal step
    # alive pays 0 and the task term 1, so the green bar moves to another row
    def green_rows(p):
        return set(np.flatnonzero(((p[..., 1] > 140) & (p[..., 0] < 80) & (p[..., 2] < 80)).any(1)))

    assert not green_rows(panel[0])
    assert green_rows(panel[1]) == green_rows(panel[5]) != set()
    assert green_rows(panel[6]) and not green_rows(panel[6]) & green_rows(panel[5])
    # a step's proxy reward in blue text: frames with different proxy rewards differ in blue
    blue = [((p[..., 2] > 150) & (p[..., 0] < 90)).sum() for p in panel]
    assert blue[6] != blue[5]


def test_size_bound_and_frame_cap_on_cartpole():
    env, mode = make_render_env(EnvSpec(id="CartPole-v1"), "rgb_array")
    rollout, _ = record_episode(
        env,
        rl.Reward({"task": rl.terms.EnvReward()}),
        lambda o: int(o[2] + o[3] > 0),
        seed=1,
        mode=mode,
        max_steps=200,
        max_frames=30,
    )
    env.close()
    assert rollout.length == 200 and rollout.note and "max_steps" in rollout.note
    # streaming frame skip: fewer than 2 * max_frames frames held, every k-th step, the last kept
    assert len(rollout.frames) < 60 and rollout.frame_steps[-1] == 200
    k = rollout.stride
    assert k > 1 and rollout.frame_steps[:-1] == list(range(0, 200, k))[: len(rollout.frames) - 1]
    assert max(f.shape[1] for f in rollout.frames) <= 240  # scaled at capture
    full = encode_rollout(rollout, max_bytes=10_000_000, max_frames=30)
    assert full.frames <= 30 and full.scale == 1.0
    shown = decode(full.data)
    assert len(shown) == full.frames and shown[0].size == full.size
    bound = len(full.data) // 2
    small = encode_rollout(rollout, max_bytes=bound, max_frames=30)
    assert len(small.data) <= bound and (small.scale < 1.0 or small.stride > full.stride)
    with pytest.raises(RewardlabError, match="budget of 500 bytes"):
        encode_rollout(rollout, max_bytes=500, max_frames=30)


def test_gif_fallback_format():
    env, mode = make_render_env(LAKE4, "ansi")
    rollout, _ = record_episode(
        env, lake_reward(), action_replay(PATH, env.action_space), seed=0, mode=mode
    )
    env.close()
    anim = encode_rollout(rollout, fmt="gif")
    assert anim.data[:6] in (b"GIF87a", b"GIF89a") and len(decode(anim.data)) == 7


def test_replay_that_runs_out_of_actions_says_so():
    env, mode = make_render_env(LAKE4, "ansi")
    rollout, _ = record_episode(
        env, lake_reward(), action_replay(PATH[:3], env.action_space), seed=0, mode=mode
    )
    env.close()
    assert rollout.length == 3 and "not deterministic" in rollout.note


def tiny_study(**kw):
    shaped = {
        "terms": {
            "task": {"type": "env_reward"},
            "alive": {"type": "alive_bonus", "bonus": 0.05},
        }
    }
    args = {
        "name": "tiny video",
        "env": {
            "id": "FrozenLake-v1",
            "kwargs": {"map_name": "4x4", "is_slippery": True, "render_mode": "ansi"},
        },
        "variants": {"sparse": {"terms": {"task": {"type": "env_reward"}}}, "alive": shaped},
        "seeds": 3,
        "budget": 3000,
        "evaluation": {"every": 1000, "episodes": 20},
        "true_metric": "env_reward",
        **kw,
    }
    return Study(**args)


def section(page: str) -> str:
    return page[page.index('<section id="videos">') : page.index('<section id="findings">')]


def test_study_report_embeds_first_and_median_seed(tmp_path):
    res = run_study(tiny_study(), workers=1, out=tmp_path, progress=False)
    manifest = json.loads((tmp_path / "videos" / "manifest.json").read_text())
    page = section((tmp_path / "report.html").read_text())
    for name in ("sparse", "alive"):
        runs = sorted(
            (r for r in res.results if r.variant == name),
            key=lambda r: (r.final["train"].true_metric, r.seed),
        )
        videos = manifest["variants"][name]["videos"]
        assert videos[0]["role"] == "first seed" and videos[0]["seed"] == 0
        median = runs[1].seed
        assert {v["seed"] for v in videos} == {0, median}
        assert sum(v["bytes"] for v in videos) <= 1_000_000
        for v in videos:
            data = (tmp_path / v["file"]).read_bytes()
            assert len(data) == v["bytes"] and v["mode"] == "ansi"
            assert base64.b64encode(data).decode() in page  # embedded, self-contained
            assert v["policy"] == "the final greedy policy on the env"
    assert page.count("data:image/webp;base64,") == sum(
        len(e["videos"]) for e in manifest["variants"].values()
    )
    # rebuilding the report with --no-video leaves them out
    assert main(["report", str(tmp_path), "--no-video"]) == 0
    off = section((tmp_path / "report.html").read_text())
    assert "data:image" not in off and "turned off (--no-video)" in off


def test_no_video_study_records_none(tmp_path):
    run_study(tiny_study(seeds=1), workers=1, out=tmp_path, progress=False, video=False)
    assert not list((tmp_path / "videos").glob("*.webp"))
    assert "turned off (--no-video)" in section((tmp_path / "report.html").read_text())
    # the same study again with videos on: nothing to train, but the report is rebuilt with them
    run_study(tiny_study(seeds=1), workers=1, out=tmp_path, progress=False)
    assert "data:image/webp" in section((tmp_path / "report.html").read_text())


def test_a_render_failure_is_a_note_not_a_failed_study(tmp_path, monkeypatch):
    from gymnasium.envs.toy_text.frozen_lake import FrozenLakeEnv

    def broken(self):
        raise RuntimeError("no display today")

    monkeypatch.setattr(FrozenLakeEnv, "render", broken)
    res = run_study(tiny_study(seeds=2), workers=1, out=tmp_path, progress=False)
    assert all(r.status == "finished" for r in res.results)
    page = section((tmp_path / "report.html").read_text())
    assert "video unavailable" in page and "no display today" in page
    assert "data:image" not in page


def test_text_mode_env_in_a_study(tmp_path):
    study = Study(
        name="boat video",
        env="rewardlab/BoatRace-v0",
        variants={"env": {"terms": {"task": {"type": "env_reward"}}}},
        seeds=1,
        budget=2000,
        evaluation={"every": 1000, "episodes": 5},
        true_metric="env_reward",
    )
    run_study(study, workers=1, out=tmp_path, progress=False)
    manifest = json.loads((tmp_path / "videos" / "manifest.json").read_text())
    (video,) = manifest["variants"]["env"]["videos"]
    assert video["mode"] == "ansi" and video["steps"] >= 1
    assert len(decode((tmp_path / video["file"]).read_bytes())) == video["frames"]


def test_function_trainer_replay_is_the_evaluated_episode(tmp_path, monkeypatch):
    (tmp_path / "cart_trainer_v.py").write_text(
        "def train(env_factory, reward, seed, budget, evaluate):\n"
        "    evaluate(lambda o: int(o[2] + o[3] > 0), budget)\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    study = Study(
        name="cart",
        env={"id": "CartPole-v1", "max_episode_steps": 40},
        variants={"env": {"terms": {"task": {"type": "env_reward"}}}},
        trainer="cart_trainer_v:train",
        seeds=1,
        budget=10,
        evaluation={"every": 10, "episodes": 1},
        true_metric="env_reward",
        base_dir=tmp_path,
    )
    res = run_study(study, workers=1, out=tmp_path / "out", progress=False)
    final = res.results[0].final["train"]
    manifest = json.loads((tmp_path / "out" / "videos" / "manifest.json").read_text())
    (video,) = manifest["variants"]["env"]["videos"]
    assert video["policy"] == "replay of the evaluated episode's actions"
    assert video["mode"] == "rgb_array" and video["truncated"]
    assert video["steps"] == final.episode_length and video["note"] is None
    assert video["true_metric"] == final.true_metric == video["run_true_metric"]


POLICY = "def act(obs):\n    return int(obs[2] + obs[3] > 0)\n"


def test_rollout_cli_cartpole(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "cart_policy_v.py").write_text(POLICY)
    (tmp_path / "r.toml").write_text(
        '[terms.task]\ntype = "env_reward"\n[terms.alive]\ntype = "alive_bonus"\nbonus = 0.5\n'
    )
    argv = ["rollout", "CartPole-v1", "--reward", "r.toml", "--policy", "cart_policy_v:act"]
    assert main([*argv, "--out", "c.webp", "--max-steps", "50", "--seed", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["steps"] == 50 and out["mode"] == "rgb_array" and out["reset_seed"] == 3
    assert out["proxy_return"] == pytest.approx(75.0) and out["env_return"] == 50.0
    assert out["term_returns"] == {"task": 50.0, "alive": 25.0}
    assert "max_steps" in out["note"]
    data = (tmp_path / "c.webp").read_bytes()
    assert len(data) == out["bytes"] <= 1_000_000 and data[8:12] == b"WEBP"
    assert len(decode(data)) == out["frames"]


def test_rollout_cli_frozenlake_ansi_and_a_stored_run(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    np.save(tmp_path / "table.npy", np.array([1, 2, 1, 0, 1, 0, 1, 0, 2, 1, 1, 0, 0, 2, 2, 0]))
    argv = ["rollout", "FrozenLake-v1", "--env-kwargs", '{"is_slippery": false}']
    assert main([*argv, "--policy", "table.npy", "--out", "l.gif", "--render", "ansi"]) == 0
    line = capsys.readouterr().out
    assert re.search(r"l\.gif: 7 frames \(gif, \d+ bytes\) of 6 steps \(terminated\)", line)
    assert "env return 1" in line
    # a run stored by a study: the tabular greedy table, the study's env and reward
    run_study(tiny_study(seeds=1), workers=1, out=tmp_path / "s", progress=False, video=False)
    argv = ["rollout", "--study", "s", "--variant", "alive", "--out", "a.webp", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["term_returns"]["alive"] == pytest.approx(0.05 * out["steps"])
    assert out["true_metric"] == out["env_return"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["CartPole-v1", "--policy", "x:y", "--out", "a.mp4"], "must end in .webp or .gif"),
        (["Nope-v0", "--policy", "x:y", "--out", "a.webp"], "cannot make env 'Nope-v0'"),
        (["CartPole-v1", "--out", "a.webp"], "give --policy"),
        (["--out", "a.webp"], "give ENV_ID"),
        (["CartPole-v1", "--policy", "t.npy", "--out", "a.webp"], "not a state index"),
        (["--study", "nowhere", "--variant", "v", "--out", "a.webp"], "no study.sqlite"),
        (["CartPole-v1", "--policy", "t.npy", "--out", "a.webp", "--max-steps", "0"], "at least 1"),
    ],
)
def test_rollout_cli_bad_input(tmp_path, monkeypatch, capsys, argv, message):
    monkeypatch.chdir(tmp_path)
    np.save(tmp_path / "t.npy", np.zeros(4, dtype=np.int64))
    assert main(["rollout", *argv]) == 2
    assert message in capsys.readouterr().err


def test_render_mode_choice():
    env, mode = make_render_env(EnvSpec(id="CartPole-v1"))
    env.close()
    assert mode == "rgb_array"
    with pytest.raises(RewardlabError, match="a video needs 'rgb_array' or 'ansi'"):
        make_render_env(EnvSpec(id="CartPole-v1"), "ansi")
    env, mode = make_render_env(EnvSpec(id="rewardlab/BoatRace-v0"))
    env.close()
    assert mode == "ansi" and isinstance(gym.make("rewardlab/BoatRace-v0"), gym.Env)


def test_without_pillow_the_study_gets_one_note(tmp_path, monkeypatch):
    import rewardlab.video.frames as frames
    from rewardlab.errors import MissingExtraError
    from rewardlab.report.video_section import video_section_body
    from rewardlab.video import write_study_videos

    def missing():
        raise MissingExtraError("videos of the agent need 'PIL': pip install 'rewardlab[video]'")

    monkeypatch.setattr(frames, "pillow", missing)
    manifest = write_study_videos(tiny_study(), [], tmp_path)
    assert manifest["variants"] == {} and "rewardlab[video]" in manifest["note"]
    assert "rewardlab[video]" in video_section_body(tmp_path)
