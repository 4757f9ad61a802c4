"""Synthetic moving-camera sequences with known ego-motion and known moving objects.

Used by ``motionscope demo`` and by the tests: a textured background seen through a camera that pans,
rotates, zooms, shakes or stays still, with textured objects moving across it on their own. Every frame
comes with the exact object mask, the object boxes and the camera transform, so detectors can be checked
against known answers without any downloaded data.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

MOTIONS = ("pan", "rotate", "zoom", "shake", "static")


@dataclass
class SyntheticObject:
    """A moving object: an axis-aligned textured ellipse or rectangle travelling at constant velocity."""

    centre: tuple[float, float]
    size: tuple[float, float]
    velocity: tuple[float, float]
    shape: str = "ellipse"


@dataclass
class SyntheticSequence:
    """Frames plus ground truth.

    Attributes
    ----------
    frames : list of ndarray
        ``(H, W, 3)`` uint8 BGR frames.
    masks : list of ndarray
        ``(H, W)`` uint8 masks, 255 where a moving object is.
    boxes : list of list of tuple
        Per frame, the ``(x1, y1, x2, y2)`` box of each visible object (x2/y2 exclusive), object order kept.
    transforms : list of ndarray
        Per frame, the 3x3 homography mapping background (world) pixels to frame pixels.
    """

    frames: list[np.ndarray] = field(default_factory=list)
    masks: list[np.ndarray] = field(default_factory=list)
    boxes: list[list[tuple[int, int, int, int]]] = field(default_factory=list)
    transforms: list[np.ndarray] = field(default_factory=list)


def textured_image(
    height: int, width: int, rng: np.random.Generator, tint: tuple[int, int, int] | None = None
) -> np.ndarray:
    """Multi-scale smooth noise in colour: enough texture everywhere for flow and keypoints."""
    img = np.zeros((height, width, 3), np.float32)
    for scale, weight in ((64, 0.5), (16, 0.3), (4, 0.2)):
        small = rng.random((max(2, height // scale), max(2, width // scale), 3)).astype(np.float32)
        img += weight * cv2.resize(small, (width, height), interpolation=cv2.INTER_CUBIC)
    img = np.clip(img, 0, 1) * 255
    if tint is not None:
        img = 0.5 * img + 0.5 * np.array(tint, np.float32)
    return np.clip(img, 0, 255).astype(np.uint8)


def camera_transform(
    motion: str, t: int, width: int, height: int, rng: np.random.Generator | None = None, speed: float = 3.0
) -> np.ndarray:
    """3x3 homography taking world pixels to frame ``t``'s pixels for the named camera motion."""
    if motion not in MOTIONS:
        raise ValueError(f"unknown camera motion {motion!r}; choose one of {MOTIONS}")
    cx, cy = width / 2.0, height / 2.0
    # The world is a larger canvas; frame 0 looks at its centre region (offset by the margin).
    margin_x, margin_y = width * 0.5, height * 0.5
    offset = np.array([[1, 0, -margin_x], [0, 1, -margin_y], [0, 0, 1]], float)
    if motion == "static":
        m = np.eye(3)
    elif motion == "pan":
        m = np.array([[1, 0, -speed * t], [0, 1, -0.3 * speed * t], [0, 0, 1]], float)
    elif motion == "shake":
        rng = rng or np.random.default_rng(t)
        dx, dy = rng.normal(0, speed, 2)
        m = np.array([[1, 0, dx], [0, 1, dy], [0, 0, 1]], float)
    else:
        angle = 0.6 * t if motion == "rotate" else 0.0
        scale = 1.0 + 0.012 * t if motion == "zoom" else 1.0
        r = cv2.getRotationMatrix2D((cx, cy), angle, scale)
        m = np.vstack([r, [0, 0, 1]])
    return m @ offset


def make_sequence(
    n_frames: int = 20,
    size: tuple[int, int] = (320, 240),
    motion: str = "pan",
    objects: list[SyntheticObject] | None = None,
    seed: int = 0,
    speed: float = 3.0,
    noise: float = 2.0,
) -> SyntheticSequence:
    """Render a synthetic sequence.

    Parameters
    ----------
    n_frames : int
        Number of frames.
    size : (width, height)
        Frame size in pixels.
    motion : str
        Camera motion: ``pan``, ``rotate``, ``zoom``, ``shake`` or ``static``.
    objects : list of SyntheticObject, optional
        Moving objects in frame coordinates; by default one ellipse crossing the frame.
    seed : int
        Random seed (textures, shake).
    speed : float
        Camera speed in px/frame for pan and shake.
    noise : float
        Standard deviation of Gaussian sensor noise added to each frame.
    """
    width, height = size
    rng = np.random.default_rng(seed)
    world = textured_image(height * 2, width * 2, rng)
    if objects is None:
        objects = [
            SyntheticObject(
                centre=(width * 0.3, height * 0.5), size=(width * 0.18, height * 0.3), velocity=(3.5, 0.5)
            )
        ]
    textures = [
        textured_image(int(o.size[1]) + 2, int(o.size[0]) + 2, rng, tint=(40 + 60 * i, 180, 220 - 50 * i))
        for i, o in enumerate(objects)
    ]
    seq = SyntheticSequence()
    shake_rng = np.random.default_rng(seed + 1)
    for t in range(n_frames):
        h = camera_transform(motion, t, width, height, shake_rng, speed)
        frame = cv2.warpPerspective(
            world, h, (width, height), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT
        )
        mask = np.zeros((height, width), np.uint8)
        boxes = []
        for obj, tex in zip(objects, textures, strict=True):
            cx = obj.centre[0] + obj.velocity[0] * t
            cy = obj.centre[1] + obj.velocity[1] * t
            w, hh = obj.size
            x1, y1 = int(round(cx - w / 2)), int(round(cy - hh / 2))
            obj_mask = np.zeros((tex.shape[0], tex.shape[1]), np.uint8)
            if obj.shape == "ellipse":
                cv2.ellipse(
                    obj_mask,
                    (tex.shape[1] // 2, tex.shape[0] // 2),
                    (int(w / 2), int(hh / 2)),
                    0,
                    0,
                    360,
                    255,
                    -1,
                )
            else:
                obj_mask[1:-1, 1:-1] = 255
            # Clip the object's sprite to the frame.
            fx1, fy1 = max(x1, 0), max(y1, 0)
            fx2, fy2 = min(x1 + tex.shape[1], width), min(y1 + tex.shape[0], height)
            if fx2 <= fx1 or fy2 <= fy1:
                boxes.append(None)
                continue
            sx1, sy1 = fx1 - x1, fy1 - y1
            sub_mask = obj_mask[sy1 : sy1 + fy2 - fy1, sx1 : sx1 + fx2 - fx1] > 0
            region = frame[fy1:fy2, fx1:fx2]
            region[sub_mask] = tex[sy1 : sy1 + fy2 - fy1, sx1 : sx1 + fx2 - fx1][sub_mask]
            mask[fy1:fy2, fx1:fx2][sub_mask] = 255
            ys, xs = np.nonzero(sub_mask)
            if len(xs):
                boxes.append(
                    (
                        int(fx1 + xs.min()),
                        int(fy1 + ys.min()),
                        int(fx1 + xs.max() + 1),
                        int(fy1 + ys.max() + 1),
                    )
                )
            else:
                boxes.append(None)
        if noise > 0:
            frame = np.clip(frame.astype(np.float32) + rng.normal(0, noise, frame.shape), 0, 255).astype(
                np.uint8
            )
        seq.frames.append(frame)
        seq.masks.append(mask)
        seq.boxes.append([b for b in boxes if b is not None])
        seq.transforms.append(h)
    return seq


def write_video(path: str, frames: list[np.ndarray], fps: float = 25.0) -> None:
    """Write frames to a video file (MJPG in .avi, mp4v otherwise)."""
    h, w = frames[0].shape[:2]
    fourcc = cv2.VideoWriter_fourcc(*("MJPG" if str(path).lower().endswith(".avi") else "mp4v"))
    writer = cv2.VideoWriter(str(path), fourcc, fps, (w, h))
    if not writer.isOpened():
        raise OSError(f"cannot open a video writer for {path}")
    try:
        for f in frames:
            writer.write(f)
    finally:
        writer.release()
