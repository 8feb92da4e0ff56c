"""Pictures of an episode: a top view with the vehicle, the gate and the path, the camera
view inset; GIF/MP4 writing."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

SIZE = 480
HALF_SPAN = 12.0  # metres shown each side of the midpoint between dock and gate


def _to_px(p: np.ndarray, centre: np.ndarray, frame: np.ndarray) -> tuple[int, int]:
    """World xy -> canvas pixel, the gate's approach direction pointing up the canvas."""
    d = p[:2] - centre[:2]
    along = d @ frame[:2, 0]
    left = d @ frame[:2, 1]
    scale = SIZE / (2 * HALF_SPAN)
    return int(SIZE / 2 - left * scale), int(SIZE / 2 - along * scale)


def top_view(env, inset: np.ndarray | None) -> np.ndarray:
    canvas = np.full((SIZE, SIZE, 3), (18, 70, 95), dtype=np.uint8)
    frame = env.gate_frame
    centre = env.gate_centre - frame[:, 0] * env.start_preset.distance[0] / 2
    for k in range(-12, 13, 2):  # 2 m grid
        for axis in (0, 1):
            a = centre + frame[:, axis] * k + frame[:, 1 - axis] * -HALF_SPAN
            b = centre + frame[:, axis] * k + frame[:, 1 - axis] * HALF_SPAN
            cv2.line(canvas, _to_px(a, centre, frame), _to_px(b, centre, frame), (28, 85, 110), 1)
    w = env.opening[0]
    g0 = env.gate_centre - frame[:, 1] * w / 2
    g1 = env.gate_centre + frame[:, 1] * w / 2
    cv2.line(canvas, _to_px(g0, centre, frame), _to_px(g1, centre, frame), (255, 120, 20), 4)
    cv2.circle(canvas, _to_px(env.target, centre, frame), 4, (255, 255, 0), -1)
    for name, body in env.world.prop_ids.items():
        cv2.circle(canvas, _to_px(env.world.body_position(body), centre, frame), 5, (200, 200, 200), 1)
    pts = [(_to_px(p, centre, frame)) for p in env.path]
    for a, b in zip(pts[:-1], pts[1:]):
        cv2.line(canvas, a, b, (120, 255, 120), 2)
    s = env.state
    heading = np.array([np.cos(s.yaw), np.sin(s.yaw), 0.0])
    side = np.array([-np.sin(s.yaw), np.cos(s.yaw), 0.0])
    tip = s.position + heading * 0.6
    tri = np.array([_to_px(tip, centre, frame), _to_px(s.position - heading * 0.3 + side * 0.3, centre, frame),
                    _to_px(s.position - heading * 0.3 - side * 0.3, centre, frame)], dtype=np.int32)
    cv2.fillConvexPoly(canvas, tri, (255, 255, 255))
    text = f"t={env.steps * env.vehicle.physics_dt:.1f}s depth={-s.position[2]:.2f}m"
    cv2.putText(canvas, text, (8, SIZE - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    if inset is not None:
        small = cv2.resize(inset, (SIZE // 3, SIZE // 3), interpolation=cv2.INTER_AREA)
        canvas[4:4 + small.shape[0], SIZE - 4 - small.shape[1]:SIZE - 4] = small
    return canvas


def write_video(frames: list[np.ndarray], path: str | Path, fps: int = 5) -> Path:
    """Frames (RGB uint8) -> GIF (by extension .gif, via Pillow) or MP4 (OpenCV)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not frames:
        raise ValueError("no frames to write")
    if path.suffix.lower() == ".gif":
        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    elif path.suffix.lower() in (".mp4", ".avi"):
        h, w = frames[0].shape[:2]
        writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
        for f in frames:
            writer.write(f[:, :, ::-1])
        writer.release()
    else:
        raise ValueError(f"video path must end in .gif or .mp4, got {str(path)!r}")
    return path


def record_episode(env, policy, path: str | Path, seed: int | None = None, fps: int = 5, max_frames: int = 400) -> dict:
    """Run one episode with ``policy(obs) -> action`` and write the top views to ``path``."""
    obs, info = env.reset(seed=seed)
    frames = [env.render()]
    done = False
    while not done and len(frames) < max_frames:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        frames.append(env.render())
        done = terminated or truncated
    write_video(frames, path, fps=fps)
    return info
