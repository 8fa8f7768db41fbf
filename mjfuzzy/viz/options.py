"""How a video is rendered (:class:`VideoOptions`) and which step each frame shows."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

__all__ = ["VideoOptions", "parse_size", "frame_steps"]


@dataclass(frozen=True)
class VideoOptions:
    """How to render a video.

    Attributes
    ----------
    fps : int
        Frames per second; frames sample the trajectory at real time.
    size : tuple of int
        Render width and height in pixels (the plot panel adds to the width).
    camera : str or None
        A camera of the scene by name, or None for :func:`default_view`'s, chosen from
        the model's geometry.
    ghost : bool
        Draw the ghost trajectory (if one is given) as a translucent copy.
    plot : bool
        Add a plot panel beside the render.
    overlay : bool
        Draw the k / t / masses text.
    quality : {"auto", "fast", "full"}
        "fast": no shadows, reflections, skybox or multisampling; "full": the model's
        visuals;
        "auto": fast on a software OpenGL renderer, full on a GPU.
    """

    fps: int = 30
    size: tuple[int, int] = (640, 480)
    camera: str | None = None
    ghost: bool = False
    plot: bool = False
    overlay: bool = True
    quality: str = "auto"

    def __post_init__(self):
        if not (isinstance(self.fps, int) and 1 <= self.fps <= 240):
            raise ConfigError(f"fps must be an integer in [1, 240]; got {self.fps}")
        w, h = self.size
        if w < 16 or h < 16:
            raise ConfigError(f"video size must be at least 16x16; got {w}x{h}")
        if w % 2 or h % 2:  # H.264 (yuv420p) takes even sizes only: refused before rendering
            raise ConfigError(f"video size must be even in both dimensions (H.264); got "
                              f"{w}x{h}: give e.g. {w + w % 2}x{h + h % 2}")
        if self.quality not in ("auto", "fast", "full"):
            raise ConfigError(f"quality must be auto, fast or full; got {self.quality!r}")


def parse_size(text: str) -> tuple[int, int]:
    """``"640x480"`` -> ``(640, 480)``."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ConfigError(f"--size must be WIDTHxHEIGHT like 640x480; got {text!r}") from None
    return w, h


def frame_steps(n_steps: int, dt: float, fps: int) -> np.ndarray:
    """The trajectory step shown by each frame, sampling real time at ``fps``."""
    duration = n_steps * dt
    n_frames = int(np.floor(duration * fps + 1e-9)) + 1
    return np.minimum(np.rint(np.arange(n_frames) / fps / dt).astype(int), n_steps)
