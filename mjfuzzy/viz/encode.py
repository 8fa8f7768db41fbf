"""Encoding frames into an mp4 or a gif (imageio's bundled ffmpeg, written behind the
drawing), reading a video back, and the mark every video mjfuzzy writes carries."""

from __future__ import annotations

import queue
import threading
from pathlib import Path

import numpy as np

from ..errors import ConfigError, RenderError

__all__ = ["VIDEO_MARK", "written_by_mjfuzzy", "read_video", "write_video"]


#: Written into every video mjfuzzy encodes (the mp4's comment tag, a gif's comment
#: block): an existing file that lacks it is not mjfuzzy's, and is replaced only with
#: ``--force``.
VIDEO_MARK = b"written by mjfuzzy"


def written_by_mjfuzzy(path) -> bool:
    """Whether the video at ``path`` carries :data:`VIDEO_MARK` (mjfuzzy encoded it)."""
    try:
        with open(path, "rb") as f:
            data = f.read(256 << 20)  # videos mjfuzzy writes are far smaller
    except OSError:
        return False
    return VIDEO_MARK in data


def _use_bundled_ffmpeg():
    import imageio_ffmpeg  # deferred: the encoder: only when writing a video
    import mediapy  # deferred: the encoder: only when writing a video

    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())  # no system ffmpeg needed
    return mediapy


def read_video(path) -> np.ndarray:
    """Read a video back with mediapy (frames, with ``.metadata``: fps, shape)."""
    return _use_bundled_ffmpeg().read_video(path)


def write_video(frames, path, fps: int) -> Path:
    """Encode frames as H.264 mp4 or gif (by suffix) with imageio-ffmpeg's ffmpeg.

    Frames are streamed to ffmpeg while they are produced (encoding overlaps rendering).
    """
    mediapy = _use_bundled_ffmpeg()
    path = Path(path)
    gif = path.suffix.lower() == ".gif"
    it = iter(frames)
    first = next(it)
    shape = first.shape[:2]
    if not gif and (shape[0] % 2 or shape[1] % 2):  # H.264 needs even sizes
        raise ConfigError(f"mp4 frames need even width and height; got {shape[1]}x{shape[0]}")
    # x264 "veryfast" halves the encoder's CPU share against "medium" at the same quality
    # target (crf 20) and a few % more bytes: on 2 cores the encoder competes with llvmpipe.
    kwargs = {"codec": "gif"} if gif else {
        "codec": "h264", "crf": 20,
        "ffmpeg_args": ["-preset", "veryfast", "-metadata",
                        f"comment={VIDEO_MARK.decode()}"]}
    try:
        with mediapy.VideoWriter(path, shape=shape, fps=fps, **kwargs) as w:
            w.add_image(first)
            write_behind(w, it)
    except (RuntimeError, BrokenPipeError) as exc:
        # Ctrl-C reaches ffmpeg too; mediapy's close then raises RuntimeError("") over the
        # KeyboardInterrupt. Give the interrupt back; any other ffmpeg failure is one line.
        cause = exc
        while cause is not None:
            if isinstance(cause, KeyboardInterrupt):
                raise KeyboardInterrupt from None
            cause = cause.__context__
        msg = " ".join(str(exc).split()) or type(exc).__name__
        raise RenderError(f"ffmpeg could not write {path.name}: {msg}") from None
    if gif:
        mark_gif(path)
    return path


#: Frames rendered ahead of the encoder (640x480: 0.9 MB each).
WRITE_AHEAD = 8


def write_behind(writer, frames) -> None:
    """Hand ``frames`` (rendered as they are pulled, on this thread) to ``writer`` (the
    ffmpeg pipe) from a second thread through a bounded queue: a write blocks until
    ffmpeg reads (the pipe holds 64 KB of a 0.9 MB frame), so rendering and encoding
    took turns; now they overlap (``python benchmarks/render.py``). The writer's error
    (ffmpeg gone: Ctrl-C reaches it too) is raised here after the queue is closed. Each
    frame must be its own array (up to :data:`WRITE_AHEAD` wait in the queue):
    :func:`render_frames` yields fresh ones."""
    q = queue.Queue(maxsize=WRITE_AHEAD)
    failed = []

    def drain():
        try:
            while (f := q.get()) is not None:
                writer.add_image(f)
        except BaseException as exc:  # noqa: BLE001 - re-raised on the caller's thread
            failed.append(exc)
            while q.get() is not None:  # let the producer finish without blocking
                pass

    t = threading.Thread(target=drain, name="mjfuzzy-video-writer", daemon=True)
    t.start()
    try:
        for f in frames:
            if failed:
                break
            q.put(f)
    finally:
        q.put(None)
        t.join()
    if failed:
        raise failed[0]


def mark_gif(path: Path) -> None:
    """Insert a GIF89a comment extension (``0x21 0xFE``) holding :data:`VIDEO_MARK`
    before the trailer byte ``0x3B``; ffmpeg's gif muxer writes no comment itself."""
    data = path.read_bytes()
    if not data.endswith(b"\x3b"):
        return
    block = b"\x21\xfe" + bytes([len(VIDEO_MARK)]) + VIDEO_MARK + b"\x00"
    path.write_bytes(data[:-1] + block + b"\x3b")
