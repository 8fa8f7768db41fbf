"""Benchmark: a 10 s, 30 fps, 640x480 video rendered and encoded, fast vs default visuals.

The arm's 1000-step MuJoCo run (10 s of simulated time) is simulated once; then the
video is rendered offscreen (MUJOCO_GL, EGL by default) and encoded to H.264 with
``quality="fast"`` (no shadows, reflections, skybox or multisampling) and with the
model's full visuals, in the same run. Prints medians and their ratio.

    python benchmarks/render.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from mjfuzzy.loop.scenarios import get_scenario, make_plant
from mjfuzzy.loop.simulate import simulate
from mjfuzzy.viz.video import VideoOptions, frame_steps, make_video, probe_gl


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    sc = get_scenario("arm")
    tr = simulate(sc, make_plant(sc, "mujoco"))
    n = len(frame_steps(tr.n_steps, sc.dt, 30))
    print(f"OpenGL renderer: {probe_gl()}; {n} frames of 640x480 "
          f"({tr.n_steps * sc.dt:.0f} s at 30 fps)")
    res = {}
    with tempfile.TemporaryDirectory() as tmp:
        for quality, reps in (("fast", args.repeats), ("full", max(1, args.repeats // 2))):
            ts = []
            for i in range(reps):
                t0 = time.perf_counter()
                make_video(tr, Path(tmp) / f"{quality}{i}.mp4", VideoOptions(quality=quality))
                ts.append(time.perf_counter() - t0)
            res[quality] = statistics.median(ts)
            size = (Path(tmp) / f"{quality}0.mp4").stat().st_size / 1024
            print(f"{quality:5s}: median {res[quality]:6.2f} s render + encode "
                  f"({res[quality] / n * 1e3:5.1f} ms/frame, {reps} runs, {size:.0f} KB)")
    print(f"ratio default visuals / fast: {res['full'] / res['fast']:.1f}x "
          f"(target: fast <= 3 s; measured {res['fast']:.2f} s)")


if __name__ == "__main__":
    main()
