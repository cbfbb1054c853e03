"""``quadenv record``: a video of one episode of any policy, agent or baseline.

The policy flies a single env made with ``render_mode="rgb_array"`` (its task by default: an
agent's own env id, the baselines' ``quadenv/Hover-v0``), built and called as in the benchmark
(:mod:`quadenv.train.policies`: batched ``predict`` with ``episode_start``). The video holds the
start frame and one frame every ``every`` steps, until the episode ends or ``steps`` steps have
run, at ``fps`` frames per second (default: real time, the env's control rate over ``every``).
MP4 goes through imageio-ffmpeg (H.264, the writer under moviepy and Gymnasium's
``RecordVideo``), GIF through imageio and Pillow.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np

FORMATS = (".mp4", ".gif")


def _writer(suffix: str):
    """The module that writes ``suffix`` videos (imageio-ffmpeg for MP4, imageio with Pillow for
    GIF), or a ``RuntimeError`` saying how to install it."""
    try:
        if suffix == ".mp4":
            import imageio_ffmpeg as module
        else:
            import imageio.v3 as module
            import PIL  # noqa: F401  (imageio's GIF plugin)
    except ImportError as error:
        package = "imageio-ffmpeg" if suffix == ".mp4" else "imageio pillow"
        raise RuntimeError(
            f"writing {suffix[1:].upper()} needs {package} ({error}): pip install {package}"
            " (moviepy, which Gymnasium's RecordVideo uses, brings both)"
        ) from None
    return module


def write_video(frames: list[np.ndarray], path: str | Path, fps: float) -> Path:
    """``frames`` (each (H, W, 3) uint8) as an MP4 (H.264, one video frame per frame) or a GIF
    at ``path``."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise ValueError(f"the video must be one of {list(FORMATS)}, got {str(path)!r}")
    if not frames:
        raise ValueError("no frames to write")
    module = _writer(suffix)
    path.parent.mkdir(parents=True, exist_ok=True)
    frames = [np.ascontiguousarray(f, dtype=np.uint8) for f in frames]
    if suffix == ".gif":
        module.imwrite(path, np.stack(frames), extension=".gif", duration=1000.0 / fps, loop=0)
        return path
    height, width = frames[0].shape[:2]
    writer = module.write_frames(
        str(path), (width, height), fps=fps, codec="libx264", pix_fmt_out="yuv420p",
        macro_block_size=2, quality=7,
    )  # fmt: skip
    writer.send(None)  # start ffmpeg
    try:
        for frame in frames:
            writer.send(frame)
    finally:
        writer.close()
    return path


def record(policy: str, env_id: str | None = None, env_kwargs: Mapping | None = None, *,
           seed: int = 0, out: str | Path = "out/record.mp4", steps: int | None = None,
           every: int | None = None, fps: float | None = None, log=print) -> dict:  # fmt: skip
    """Fly one episode of ``policy`` (a name or path, :func:`quadenv.train.policies.resolve`) and
    write its video to ``out``; returns what was written (path, frames, steps, how it ended)."""
    import gymnasium as gym

    import quadenv  # noqa: F401  (registers the envs)
    from quadenv.train.policies import one_torch_thread, resolve

    out = Path(out)
    if out.suffix.lower() not in FORMATS:
        raise ValueError(f"--out must end in one of {list(FORMATS)}, got {str(out)!r}")
    if steps is not None and (isinstance(steps, bool) or not isinstance(steps, int) or steps < 1):
        raise ValueError(f"steps must be a positive integer, got {steps!r}")
    if every is None:
        every = 2 if out.suffix.lower() == ".gif" else 1  # GIF players show at most 50 frames/s
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ValueError(f"every must be a positive integer, got {every!r}")
    _writer(out.suffix.lower())  # fail before the flight where no writer is installed
    source = resolve(policy)
    env_id = env_id or (source.tasks[0] if source.tasks else "quadenv/Hover-v0")
    if not source.applies_to(env_id):
        raise ValueError(f"policy {source.name!r}: {source.why_not(env_id)}")
    kwargs = {**dict(env_kwargs or {}), **source.env_kwargs}
    env = gym.make(env_id, render_mode="rgb_array", **kwargs)
    start = time.perf_counter()
    try:
        with one_torch_thread():
            actor = source.build(env, None, seed)
            obs, info = env.reset(seed=seed)
            frames = [env.render()]
            episode_start = np.ones(1, dtype=bool)
            state, taken, ret, ended = None, 0, 0.0, "steps"
            while steps is None or taken < steps:
                action, state = actor.predict(
                    obs[None], state=state, episode_start=episode_start, deterministic=True
                )
                obs, reward, terminated, truncated, info = env.step(np.asarray(action)[0])
                episode_start[:] = False
                taken += 1
                ret += float(reward)
                if taken % every == 0:
                    frames.append(env.render())
                if terminated or truncated:
                    ended = info.get("termination_reason", "truncated")
                    break
        dt = env.unwrapped.dt
    finally:
        env.close()
    fps = fps if fps is not None else 1.0 / (dt * every)
    write_video(frames, out, fps)
    result = {
        "path": str(out),
        "policy": source.name,
        "env_id": env_id,
        "seed": seed,
        "frames": len(frames),
        "steps": taken,
        "ended": ended,
        "return": ret,
        "fps": fps,
        "wall_s": time.perf_counter() - start,
    }
    log(
        f"record: {source.name} on {env_id} (seed {seed}): {taken} steps ({ended}), return"
        f" {ret:.1f}; {len(frames)} frames at {fps:g} fps -> {out}"
    )
    return result
