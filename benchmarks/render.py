"""Benchmark: a 10 s, 30 fps, 640x480 video rendered and encoded, fast vs default visuals,
its frames drawn in forked processes (the default) vs in this one, and where the time goes.

The arm's 1000-step MuJoCo run (10 s of simulated time) is simulated once; then the
video is rendered offscreen (MUJOCO_GL, EGL by default) and encoded to H.264 with
``quality="fast"`` (no shadows, reflections, skybox or multisampling) and with the
model's full visuals, in the same run; the fast one also with its frames drawn in this
process alone (``workers=1``). This process makes no OpenGL context before those runs
(the renderer's name comes from a subprocess), so the default draws in processes. Prints
medians and their ratios, then the parts of the fast video timed alone: the OpenGL work
per frame (``mjr_render`` and the readback that waits for it) with the renderer's
threads as they are and with one (``LP_NUM_THREADS=1``, a subprocess: what a frame
costs in CPU), the text overlay, and the encoder on frames already rendered; the CPU
floor printed is (OpenGL CPU + encoder) / CPUs.

    python benchmarks/render.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mjfuzzy.loop.simulate import simulate
from mjfuzzy.scenario.registry import get_scenario, make_plant
from mjfuzzy.viz.video import VideoOptions, frame_steps, make_video, read_video, render_workers


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    sc = get_scenario("arm")
    tr = simulate(sc, make_plant(sc, "mujoco"))
    n = len(frame_steps(tr.n_steps, sc.dt, 30))
    print(f"OpenGL renderer: {gl_name()}; {n} frames of 640x480 "
          f"({tr.n_steps * sc.dt:.0f} s at 30 fps); drawing processes: {render_workers(n)}")
    res = {}
    variants = (("fast", "fast", 0, args.repeats), ("fast, 1 process", "fast", 1, args.repeats),
                ("full", "full", 0, max(1, args.repeats // 2)))
    with tempfile.TemporaryDirectory() as tmp:
        for label, quality, workers, reps in variants:
            ts = []
            for i in range(reps):
                path = Path(tmp) / f"{quality}{workers}{i}.mp4"
                t0 = time.perf_counter()
                make_video(tr, path, VideoOptions(quality=quality), workers=workers)
                ts.append(time.perf_counter() - t0)
            res[label] = statistics.median(ts)
            size = path.stat().st_size / 1024
            print(f"{label:15s}: median {res[label]:6.2f} s render + encode "
                  f"({res[label] / n * 1e3:5.1f} ms/frame, {reps} runs, {size:.0f} KB)")
        same = read_video(Path(tmp) / "fast00.mp4").tobytes() == \
            read_video(Path(tmp) / "fast10.mp4").tobytes()
    print(f"ratio default visuals / fast: {res['full'] / res['fast']:.1f}x; one process / "
          f"processes: {res['fast, 1 process'] / res['fast']:.2f}x (decoded videos "
          f"{'identical' if same else 'DIFFERENT'}); target: fast <= 3 s; measured "
          f"{res['fast']:.2f} s")
    profile(tr, n)


def gl_name() -> str:
    """The OpenGL renderer's name, from a subprocess (this one makes no context)."""
    out = subprocess.run([sys.executable, "-c", "from mjfuzzy.viz.video import probe_gl; "
                          "print(probe_gl())"], capture_output=True, text=True, check=True)
    return out.stdout.strip().splitlines()[-1]


GL_CODE = """
import os, statistics, time, numpy as np
from mjfuzzy.scenario.registry import get_scenario, make_plant
from mjfuzzy.loop.simulate import simulate
from mjfuzzy.viz.video import Renderer, scene_model, trajectory_qpos
sc = get_scenario("arm"); tr = simulate(sc, make_plant(sc, "mujoco"), steps=300)
r = Renderer(scene_model(tr), (640, 480), "fast")
q = trajectory_qpos(tr, r.model.nq)
ts = []
for i in range(120):
    t0 = time.perf_counter(); r.frame(q[i]); ts.append(time.perf_counter() - t0)
print(statistics.median(ts))
"""


def gl_frame_ms(threads: str | None) -> float:
    """Median ms of one fast 640x480 frame (render + readback), in a subprocess with
    ``LP_NUM_THREADS`` set to ``threads`` (None: the renderer's default)."""
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "egl")
    if threads is not None:
        env["LP_NUM_THREADS"] = threads
    out = subprocess.run([sys.executable, "-c", GL_CODE], env=env, capture_output=True,
                         text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1]) * 1e3


def profile(tr, n):
    """The fast video's parts timed alone, and the CPU floor they imply."""
    from mjfuzzy.viz.frames import Frames as _Frames
    from mjfuzzy.viz.overlay import TextOverlay as _TextOverlay
    from mjfuzzy.viz.overlay import overlay_lines as _overlay_lines
    from mjfuzzy.viz.scene import params_history
    from mjfuzzy.viz.video import render_frames, write_video

    gl, gl1 = gl_frame_ms(None), gl_frame_ms("1")
    t0 = time.perf_counter()
    start = _Frames(tr, VideoOptions(quality="fast"))  # the renderer and its contexts
    start.frame(0)
    first = time.perf_counter() - t0
    start.close()
    frames = list(render_frames(tr, VideoOptions(quality="fast", overlay=False)))
    text, hist = _TextOverlay(480), params_history(tr)
    t0 = time.perf_counter()
    for i, k in enumerate(frame_steps(tr.n_steps, tr.config["dt"], 30)):
        text.draw(frames[i], _overlay_lines(tr, int(k), hist))
    overlay = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        write_video(iter(frames), Path(tmp) / "v.mp4", 30)
        encode = time.perf_counter() - t0
    cpus = os.cpu_count() or 1
    floor = (gl1 * n / 1e3 + encode) / cpus
    print(f"profile (fast): OpenGL {gl:.1f} ms/frame as run ({gl1:.1f} ms on one thread: "
          f"{gl1 * n / 1e3:.2f} CPU-s for {n} frames); overlay {overlay / n * 1e3:.1f} "
          f"ms/frame; encoder alone {encode:.2f} s; a drawer's start (renderer, OpenGL "
          f"and MuJoCo render contexts, first frame) {first:.2f} s; CPU floor (OpenGL on "
          f"one thread + encoder) / {cpus} CPUs = {floor:.2f} s")


if __name__ == "__main__":
    main()
