"""Videos and contact sheets of simulated episodes: head camera beside a third-person view."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from xbg.dataset.atomic import write_bytes_atomic
from xbg.sim.env import SimEnv
from xbg.sim.expert import Expert
from xbg.sim.render import SideCamera
from xbg.sim.scene import Scene
from xbg.spec.timing import TIMING


def side_by_side(head_rgb: np.ndarray, third_rgb: np.ndarray) -> np.ndarray:
    """(H, W1 + W2, 3) uint8: the head image scaled to the third-person height, then it."""
    h = third_rgb.shape[0]
    head = np.asarray(Image.fromarray(head_rgb).resize((h, h), Image.Resampling.BILINEAR))
    return np.concatenate([head, third_rgb], axis=1)


def render_episode(scene: Scene, *, image_size: int = TIMING.image_size, every: int = 2,
                   max_frames: int | None = None) -> list[np.ndarray]:  # fmt: skip
    """Run the expert on ``scene``; side-by-side frames (every ``every``-th 30 Hz frame)."""
    env = SimEnv(image_size=image_size)
    obs = env.reset(scene)
    side = SideCamera(env.model)  # type: ignore[arg-type]
    expert = Expert(scene)
    frames = [side_by_side(obs.rgb, side.render(env.data))]
    n = scene.n_frames if max_frames is None else min(max_frames, scene.n_frames)
    for i in range(1, n):
        q, w = expert.act(env)
        obs = env.step(q, w)
        if i % every == 0:
            frames.append(side_by_side(obs.rgb, side.render(env.data)))
    side.close()
    env.close()
    return frames


def write_video(frames: list[np.ndarray], path: Path, *, fps: float = 15.0) -> Path:
    """GIF via pillow (``.gif``) or MP4 via PyAV (``.mp4``, only when ``av`` is installed)."""
    path = Path(path)
    if path.suffix == ".gif":
        import io

        images = [Image.fromarray(f) for f in frames]
        buf = io.BytesIO()
        images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
        write_bytes_atomic(path, buf.getvalue())
        return path
    if path.suffix == ".mp4":
        try:
            import av  # type: ignore[import-not-found]
        except ImportError as exc:
            raise ValueError(f"{path}: writing mp4 needs PyAV (pip install av); write a .gif instead") from exc
        tmp = path.with_name(f".{path.name}.tmp.mp4")
        with av.open(str(tmp), mode="w") as container:
            stream = container.add_stream("libx264", rate=int(fps))
            stream.height, stream.width = frames[0].shape[0] // 2 * 2, frames[0].shape[1] // 2 * 2
            stream.pix_fmt = "yuv420p"
            for f in frames:
                frame = av.VideoFrame.from_ndarray(f[: stream.height, : stream.width], format="rgb24")
                container.mux(stream.encode(frame))
            container.mux(stream.encode())
        tmp.replace(path)
        return path
    raise ValueError(f"{path}: unsupported video format {path.suffix!r}; use .gif or .mp4")


def contact_sheet(rows: list[tuple[str, list[np.ndarray]]], path: Path) -> Path:
    """A PNG grid: one row per (label, frames); frames must share a shape."""
    from PIL import ImageDraw

    tiles = [np.concatenate(frames, axis=1) for _, frames in rows]
    width = max(t.shape[1] for t in tiles)
    label_w = 150
    sheet = Image.new("RGB", (width + label_w, sum(t.shape[0] for t in tiles)), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    y = 0
    for (label, _), tile in zip(rows, tiles, strict=True):
        sheet.paste(Image.fromarray(tile), (label_w, y))
        draw.text((6, y + tile.shape[0] // 2 - 6), label, fill=(0, 0, 0))
        y += tile.shape[0]
    import io

    buf = io.BytesIO()
    sheet.save(buf, format="PNG")
    write_bytes_atomic(Path(path), buf.getvalue())
    return Path(path)


def behaviour_sheet(path: Path, *, seed: int = 0, image_size: int = TIMING.image_size, appearance: str = "train") -> Path:
    """A PNG with one row per behaviour (scene seed ``seed + row``): head-camera frames before,
    at and after the cue."""
    from xbg.spec.behaviours import BEHAVIOURS

    rows = []
    for k, behaviour in enumerate(BEHAVIOURS):
        # seed + k: the appearance is drawn first from the seed, so equal seeds look alike.
        scene = Scene.sample(behaviour, seed + k, appearance=appearance)  # type: ignore[arg-type]
        seg = scene.segments[0]
        env = SimEnv(image_size=image_size)
        obs = env.reset(scene)
        expert = Expert(scene)
        later = seg.release_s + 1.5 if seg.release_s else seg.cue_s + 3.0
        if seg.walk_s:
            later = seg.walk_start_s + 3.0
        wanted = [1.0, seg.cue_s + 0.5, seg.cue_s + 2.0, min(later, scene.duration_s - 0.1)]
        if behaviour in ("idle", "passerby"):
            wanted = [scene.duration_s * f for f in (0.15, 0.4, 0.6, 0.85)]
        frames_at = sorted({int(round(t * 30)) for t in wanted})
        picked = []
        for i in range(1, scene.n_frames):
            obs = env.step(*expert.act(env))
            if i in frames_at:
                picked.append(obs.rgb)
            if len(picked) == len(frames_at):
                break
        env.close()
        rows.append((behaviour, picked))
    return contact_sheet(rows, path)
