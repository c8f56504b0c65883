"""Videos of a run's deterministic policy: an MJX unroll recorded on the device, rendered on the host.

:func:`record_episodes` runs ``episodes`` episodes in one jitted, vmapped
unroll (a ``lax.scan`` over the T steps) and returns, per episode and frame
(the reset state plus T steps, so T + 1 frames), ``qpos``, ``mocap_pos`` and
``mocap_quat`` (the target is a site on the "target" mocap body, the obstacle
the "obstacle" mocap body), and the episode's outcome. Episode ``i`` is the
same episode as evaluation episode ``i`` of ``eval.py --seed S``.

:func:`render_frames` sets those into an ``MjData`` of ``env.mj_model``,
calls ``mj_forward`` and renders each frame with ``mujoco.Renderer`` from the
scene's fixed camera "workspace", with a frame counter and the episode's
outcome drawn on it (PIL). :func:`write_video` writes mp4 (imageio-ffmpeg) or
gif (pillow). Rendering needs a headless OpenGL backend: :func:`select_gl_backend`
finds one (EGL, then OSMesa) unless ``MUJOCO_GL`` names one.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import os
import subprocess
import sys
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ddpg_jax.spec import RunError

CAMERA = "workspace"  # the scene XML's fixed camera; it frames the table, arm and lift
GL_BACKENDS = ("egl", "osmesa")
OUTCOME_TEXT = {"success": "success", "failed_to_reach": "failed to reach", "collided": "collided"}
OUTCOME_COLOR = {
    "success": (40, 160, 40),
    "failed_to_reach": (200, 120, 0),
    "collided": (200, 0, 0),
}
VIDEO_SUFFIXES = (".mp4", ".gif")

_PROBE = """
import mujoco
m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size="0.1"/></worldbody></mujoco>')
d = mujoco.MjData(m)
mujoco.mj_forward(m, d)
r = mujoco.Renderer(m, 8, 8)
r.update_scene(d)
r.render()
r.close()
"""


# ------------------------------------------------------------ OpenGL backend


@contextlib.contextmanager
def quiet_fork_warning() -> Iterator[None]:
    """Silences JAX's "os.fork() was called" RuntimeWarning, and no other warning.

    For code that starts a process which execs at once (ffmpeg through imageio, a probe
    interpreter): the deadlock JAX warns of needs a forked child that goes on running
    this process's threads, which an exec does not.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", r"os\.fork\(\) was called", RuntimeWarning)
        yield


def _probe(name: str) -> str | None:
    """None if MuJoCo renders with MUJOCO_GL=name (in a fresh process), else why not."""
    env = {k: v for k, v in os.environ.items() if k != "PYOPENGL_PLATFORM"}
    env["MUJOCO_GL"] = name
    try:
        with quiet_fork_warning():
            done = subprocess.run(
                [sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=120
            )
    except (OSError, subprocess.TimeoutExpired) as e:
        return type(e).__name__
    if done.returncode == 0:
        return None
    lines = [line.strip() for line in done.stderr.strip().splitlines() if line.strip()]
    return lines[-1] if lines else f"exit code {done.returncode}"


def _install(name: str) -> None:
    """Makes this process's mujoco render through ``name``."""
    if "mujoco" not in sys.modules:
        os.environ["MUJOCO_GL"] = name  # mujoco reads it on import
        return
    from mujoco import gl_context

    if getattr(gl_context, "_MUJOCO_GL", None) == name and gl_context.GLContext is not None:
        return
    # mujoco was imported with another MUJOCO_GL (e.g. "disable"): swap its context class.
    # mujoco.Renderer looks gl_context.GLContext up each time it builds a context.
    try:
        if name == "egl":
            from mujoco.egl import GLContext
        elif name == "osmesa":
            from mujoco.osmesa import GLContext
        else:
            from mujoco.glfw import GLContext
    except Exception as e:  # PyOpenGL already bound to another platform, missing library
        raise RunError(
            f"cannot switch MuJoCo's renderer to MUJOCO_GL={name} in this process ({e}); "
            f"set MUJOCO_GL={name} before starting it"
        ) from None
    gl_context.GLContext = GLContext
    os.environ["MUJOCO_GL"] = name


@functools.cache
def select_gl_backend() -> str:
    """The OpenGL backend MuJoCo renders with here; sets it up for this process.

    ``MUJOCO_GL`` naming a backend (egl, osmesa, glfw, glx) is used as given;
    unset (or "disable"): EGL, then OSMesa, each tried in a subprocess. Raises
    RunError (one line) when none works.
    """
    requested = os.environ.get("MUJOCO_GL", "").strip().lower()
    candidates = (requested,) if requested in ("egl", "osmesa", "glfw", "glx") else GL_BACKENDS
    failures = []
    for name in candidates:
        why = _probe(name)
        if why is None:
            _install("glfw" if name == "glx" else name)
            return name
        failures.append(f"MUJOCO_GL={name}: {why}")
    raise RunError(
        "no OpenGL backend for MuJoCo's renderer ("
        + "; ".join(failures)
        + "): install EGL (apt-get install libegl1 libgl1) or OSMesa (apt-get install libosmesa6)"
    )


# ------------------------------------------------------------ the MJX unroll


@dataclasses.dataclass(frozen=True)
class Recording:
    """Host arrays of ``episodes`` episodes, T + 1 frames each (reset state first)."""

    qpos: np.ndarray  # (E, T + 1, nq)
    mocap_pos: np.ndarray  # (E, T + 1, nmocap, 3)
    mocap_quat: np.ndarray  # (E, T + 1, nmocap, 4)
    outcomes: tuple[str, ...]  # per episode: "success", "failed_to_reach" or "collided"
    distance: np.ndarray  # (E, T + 1) block-target distance
    fps: float = 25.0

    @property
    def episodes(self) -> int:
        return int(self.qpos.shape[0])

    @property
    def frames_per_episode(self) -> int:
        return int(self.qpos.shape[1])


def outcome_names(is_success, collided) -> tuple[str, ...]:
    """Per-episode outcome, as Table I partitions them (success beats collision)."""
    success = np.asarray(is_success) > 0.5
    hit = np.asarray(collided) > 0.5
    return tuple(
        "success" if s else ("collided" if c else "failed_to_reach")
        for s, c in zip(success, hit, strict=True)
    )


def make_record_fn(env, config, episodes: int):
    """Jitted ``(actor_params, normalizer, key) -> dict`` of per-step state, (E, T + 1, ...).

    Episode ``i`` resets from ``fold_in(key, i)`` as in ddpg_jax.evaluation.
    """
    import jax
    import jax.numpy as jnp

    from ddpg_jax.evaluation import policy_unroll
    from ddpg_jax.training import networks_for

    networks = networks_for(env, config)

    def frame(state):
        d = state.data
        return {
            "qpos": d.qpos,
            "mocap_pos": d.mocap_pos,
            "mocap_quat": d.mocap_quat,
            "distance": state.metrics["distance"],
        }

    def record(actor_params, normalizer, key):
        index = jnp.arange(episodes, dtype=jnp.int32)
        final, frames = policy_unroll(
            env, networks, actor_params, normalizer, key, index, record=frame
        )
        out = jax.tree.map(lambda f: jnp.swapaxes(f, 0, 1), frames)  # (E, T + 1, ...)
        out["is_success"] = final.metrics["is_success"]
        out["collided"] = final.metrics["collided"]
        return out

    return jax.jit(record)


def record_episodes(policy, episodes: int, *, seed: int = 0) -> Recording:
    """Runs ``episodes`` episodes of ``policy`` (a trained.PolicyCheckpoint) in MJX."""
    import jax

    from ddpg_jax.evaluation import EVAL_STREAM

    if policy.spec.env != "fetch":
        raise RunError(
            f"--video renders the MJX Fetch scene; {policy.run_dir} is a {policy.spec.env!r} run"
        )
    key = jax.random.fold_in(jax.random.PRNGKey(seed), EVAL_STREAM)
    fn = make_record_fn(policy.env, policy.spec.ddpg, episodes)
    out = jax.device_get(fn(policy.actor_params, policy.normalizer, key))
    return Recording(
        qpos=np.asarray(out["qpos"]),
        mocap_pos=np.asarray(out["mocap_pos"]),
        mocap_quat=np.asarray(out["mocap_quat"]),
        outcomes=outcome_names(out["is_success"], out["collided"]),
        distance=np.asarray(out["distance"]),
        fps=1.0 / float(policy.env.dt),
    )


# ------------------------------------------------------------ rendering


def _overlay(pixels: np.ndarray, lines: list[tuple[str, tuple[int, int, int]]]) -> np.ndarray:
    from PIL import Image, ImageDraw, ImageFont

    image = Image.fromarray(pixels)
    draw = ImageDraw.Draw(image)
    size = max(8, image.height // 24)
    try:
        font = ImageFont.load_default(size=size)
    except TypeError:  # old pillow: a fixed bitmap font
        font = ImageFont.load_default()
    y = 2
    for text, color in lines:
        draw.text((4, y), text, fill=color, font=font, stroke_width=1, stroke_fill=(255, 255, 255))
        y += size + 2
    return np.asarray(image)


def render_frames(
    model,
    recording: Recording,
    *,
    height: int = 480,
    width: int = 640,
    camera: str | object = CAMERA,
    overlay: bool = True,
) -> Iterator[np.ndarray]:
    """Frames (height, width, 3) uint8 of every episode in turn, T + 1 each."""
    import mujoco

    select_gl_backend()
    if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
        model.vis.global_.offwidth = max(width, model.vis.global_.offwidth)
        model.vis.global_.offheight = max(height, model.vis.global_.offheight)
    data = mujoco.MjData(model)
    try:
        renderer = mujoco.Renderer(model, height, width)
    except Exception as e:
        raise RunError(f"MuJoCo's renderer failed: {e}") from None
    try:
        last = recording.frames_per_episode - 1
        for e in range(recording.episodes):
            outcome = recording.outcomes[e]
            for t in range(recording.frames_per_episode):
                data.qpos[:] = recording.qpos[e, t]
                data.mocap_pos[:] = recording.mocap_pos[e, t]
                data.mocap_quat[:] = recording.mocap_quat[e, t]
                mujoco.mj_forward(model, data)
                renderer.update_scene(data, camera=camera)
                pixels = renderer.render()
                if overlay:
                    pixels = _overlay(
                        pixels,
                        [
                            (f"episode {e + 1}/{recording.episodes}  step {t}/{last}", (0, 0, 0)),
                            (
                                f"{OUTCOME_TEXT[outcome]}  d={recording.distance[e, t]:.3f} m",
                                OUTCOME_COLOR[outcome],
                            ),
                        ],
                    )
                yield np.ascontiguousarray(pixels)
    finally:
        renderer.close()


# ------------------------------------------------------------ files


def mp4_available() -> bool:
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        return False
    return True


def video_path(path: str | Path) -> tuple[Path, str | None]:
    """(the path written, a notice): .mp4 falls back to .gif without imageio-ffmpeg."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise RunError(f"--video: write .mp4 or .gif, got {path.name!r}")
    if suffix == ".mp4" and not mp4_available():
        gif = path.with_suffix(".gif")
        return gif, (
            f"imageio-ffmpeg is not installed, so no mp4: writing {gif} instead "
            "(pip install imageio-ffmpeg for mp4)"
        )
    return path, None


def write_video(path: str | Path, frames, fps: float) -> int:
    """Writes the frames to ``path`` (.mp4 or .gif); returns how many were written."""
    path = Path(path)
    if not path.parent.is_dir():
        raise RunError(f"--video: no such directory {path.parent}")
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)
    count = 0
    stack = contextlib.ExitStack()
    try:
        if path.suffix.lower() == ".mp4":
            import imageio.v2 as imageio

            stack.enter_context(quiet_fork_warning())  # imageio-ffmpeg forks ffmpeg
            with imageio.get_writer(
                tmp,
                fps=fps,
                codec="libx264",
                quality=7,
                macro_block_size=2,  # H.264's 4:2:0 needs even sizes; no rescale to 16s
                ffmpeg_log_level="error",
            ) as writer:
                for frame in frames:
                    writer.append_data(frame)
                    count += 1
        else:
            from PIL import Image

            images = [Image.fromarray(frame) for frame in frames]
            count = len(images)
            if count == 0:
                raise RunError("no frames to write")
            images[0].save(
                tmp,
                save_all=True,
                append_images=images[1:],
                duration=round(1000 / fps),
                loop=0,
                optimize=False,
            )
        os.replace(tmp, path)
    except OSError as e:
        raise RunError(f"cannot write {path}: {e}") from None
    finally:
        stack.close()
        if tmp.exists():
            tmp.unlink()
    return count


def render_video(
    policy,
    out: str | Path,
    *,
    episodes: int = 4,
    seed: int = 0,
    height: int = 480,
    width: int = 640,
) -> dict:
    """Records ``episodes`` MJX episodes of ``policy`` and writes them to ``out``."""
    if episodes < 1:
        raise RunError(f"--video-episodes must be a positive int, got {episodes}")
    if height < 16 or width < 16:
        raise RunError(f"--video-size must be at least 16x16, got {width}x{height}")
    path, notice = video_path(out)
    select_gl_backend()  # fail before the unroll compiles
    recording = record_episodes(policy, episodes, seed=seed)
    frames = render_frames(policy.env.mj_model, recording, height=height, width=width)
    count = write_video(path, frames, recording.fps)
    return {
        "path": str(path),
        "notice": notice,
        "frames": count,
        "episodes": recording.episodes,
        "frames_per_episode": recording.frames_per_episode,
        "outcomes": list(recording.outcomes),
        "fps": recording.fps,
        "gl_backend": select_gl_backend(),
    }
