"""``quadenv record``: a video of one episode, its frame count, and its errors."""

from __future__ import annotations

import sys

import pytest

from quadenv.train.cli import main
from quadenv.train.record import record


def mp4_frames(path) -> int:
    import imageio_ffmpeg

    return imageio_ffmpeg.count_frames_and_secs(str(path))[0]


def test_mp4_has_the_start_frame_and_one_per_step(tmp_path, capsys):
    out = tmp_path / "cascade.mp4"
    assert main(["record", "--policy", "cascade", "--steps", "30", "--out", str(out)]) == 0
    assert mp4_frames(out) == 31
    assert "31 frames at 100 fps" in capsys.readouterr().out


def test_gif_every_other_step_until_the_episode_ends(tmp_path):
    from PIL import Image

    out = tmp_path / "random.gif"
    result = record(
        "random", "quadenv/Checkpoint-v0", {"layout": "random"}, seed=3, out=out, log=lambda *a: None
    )
    assert result["ended"] in ("tilt", "out_of_bounds")  # random actions crash within seconds
    assert result["frames"] == 1 + result["steps"] // 2
    with Image.open(out) as gif:
        assert gif.n_frames == result["frames"] and gif.size == (480, 480)


def test_env_keywords_reach_the_env(tmp_path):
    out = tmp_path / "tracker.mp4"
    env = ["--env", "quadenv/Checkpoint-v0", "--set", "layout=random"]
    wind = ["--set", "disturbances.wind_velocity=[1, 0, 0]"]
    argv = ["record", "--policy", "tracker", *env, *wind, "--steps", "5", "--out", str(out)]
    assert main(argv) == 0
    assert mp4_frames(out) == 6
    assert main([*argv[:-2], "--set", "nonsense=1", "--out", str(out)]) == 2


def test_an_env_config_gives_the_env_and_set_changes_it(tmp_path, monkeypatch):
    import quadenv.train.record as rec

    seen = {}

    def fake_record(policy, env_id, env_kwargs, **kwargs):
        seen.update(policy=policy, env_id=env_id, env_kwargs=env_kwargs)

    monkeypatch.setattr(rec, "record", fake_record)
    argv = ["record", "--policy", "tracker", "--config", "envs/checkpoint-random",
            "--set", "reach_radius=0.3", "--out", str(tmp_path / "x.mp4")]  # fmt: skip
    assert main(argv) == 0
    assert seen["env_id"] == "quadenv/Checkpoint-v0"
    assert seen["env_kwargs"]["layout"] == "random" and seen["env_kwargs"]["reach_radius"] == 0.3


def test_unknown_policy_is_a_clear_error(tmp_path, capsys):
    assert main(["record", "--policy", "nobody", "--out", str(tmp_path / "x.mp4")]) == 2
    err = capsys.readouterr().err
    assert "quadenv record: error: unknown policy 'nobody'" in err and "cascade" in err


def test_bad_output_name(tmp_path, capsys):
    assert main(["record", "--policy", "cascade", "--out", str(tmp_path / "x.avi")]) == 2
    assert ".mp4" in capsys.readouterr().err


def test_missing_writer_says_what_to_install(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import fails
    assert main(["record", "--policy", "cascade", "--out", str(tmp_path / "x.mp4")]) == 2
    err = capsys.readouterr().err
    assert "pip install imageio-ffmpeg" in err
    assert not (tmp_path / "x.mp4").exists()


def test_help(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["record", "--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    for option in ("--policy", "--env", "--set", "--seed", "--out", "--steps"):
        assert option in out
