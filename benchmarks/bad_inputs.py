"""Check: how the CLI answers bad inputs (the cases of issue 19).

Each case runs the installed ``mjfuzzy`` command in its own fresh temporary folder (the
working directory), with a timeout, after preparing the inputs it needs there (a sweep
to clobber, a foreign video, a broken MJCF, a file that is not UTF-8, ...). Most cases
should exit 2 with one line on stderr and leave nothing behind; the others (concurrent
writers, Ctrl-C, ``--wait``) say what they expect in their last column. Prints one
markdown table row per case::

    | # | case | command | exit | stderr lines | first stderr line | left behind |

"stderr lines" counts the non-empty lines that are not progress bars; "left behind" lists
what the command created in its folder (the case's own inputs, recorded before it ran,
excluded), ``TRACEBACK`` where stderr holds one, and for the data-loss cases whether the
protected data survived. A summary line ends the output. Takes a few minutes on 2 cores
(``mjfuzzy beyond``, case 26, most of it; it is skipped past ``--budget``).

    python benchmarks/bad_inputs.py [--timeout 300] [--budget 600] [--only 4,5,27]
                                    [--hostile] [--before DIR]

``--hostile`` then runs the cases of issue 31 too (a shared machine, files from elsewhere:
``benchmarks/hostile_*.py``, through ``benchmarks/hostile.py``), before (``--before``, an
older checkout) and after.

Run it from anywhere (``MUJOCO_GL=egl`` is set unless given); it uses the ``mjfuzzy``
next to this Python, else the one on ``PATH``, else ``python -m mjfuzzy.cli``.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from mjfuzzy.output.locks import _lock_path

TINY = """name = "tiny"
scenario = "pendulum"
steps = 20
seeds = 1
[axes]
m = [1.0, 2.0]
"""

# long enough for two sweeps started together to overlap (~3 s of cells on one core)
LONG = """name = "long"
scenario = "pendulum"
steps = 3000
seeds = 1
[axes]
m = [1.0, 1.5, 2.0, 2.5, 3.0, 3.5]
"""

# long enough to still be running ~8 s in on a 2-worker Dask cluster
TINY_LONG = """name = "tiny_long"
scenario = "pendulum"
steps = 3000
seeds = 1
[axes]
m = { linspace = [1.0, 4.0, 40] }
"""

MJCF = """<mujoco model="tiny_pendulum">
  <option timestep="{timestep}"/>
  <worldbody>
    <body name="pole" pos="0 0 1">
      <joint name="hinge" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.5" size="0.02" mass="1"/>
    </body>{extra}
  </worldbody>
  <actuator>
    <motor name="motor" joint="hinge" gear="1"/>
  </actuator>
</mujoco>
"""

NOT_UTF8 = b"\xff\xfe\x00bad"


def mjcf_flags(joints: str = "hinge", mjcf: str = "m.xml") -> list[str]:
    """``--plant mjcf`` on the pendulum scenario: the model's hinge and motor, 5 steps."""
    return ["--plant", "mjcf", "--mjcf", mjcf, "--joints", joints, "--actuators", "motor",
            "--no-schedule", "--steps", "5"]


PROGRESS = re.compile(r"\d+%\||[a-z]+/s\]|\ds/[a-z]+\]")


def mjfuzzy_command() -> list[str]:
    """The command that runs the CLI: the script next to this Python, on PATH, or -m."""
    here = Path(sys.executable).with_name("mjfuzzy")
    if here.exists():
        return [str(here)]
    found = shutil.which("mjfuzzy")
    return [found] if found else [sys.executable, "-m", "mjfuzzy.cli"]


MJFUZZY = mjfuzzy_command()


@dataclass
class Result:
    """One table row.

    Attributes
    ----------
    num, case, cmd : str
        Case number (with a letter for its variants), what it is, the command shown.
    exit : str
        The exit status (``timeout`` when killed), or one per process.
    stderr : str
        The stderr that is counted and quoted.
    left : list of str
        What the command created, then notes (``TRACEBACK``, checks).
    new : list of str
        What the command created alone.
    ok : bool or None
        The case's own expectation met (None: the default, exit 2, one line, nothing).
    why : str
        For the summary, where the row is not exit 2 / one line / nothing left.
    """

    num: str
    case: str
    cmd: str
    exit: str
    stderr: str
    left: list = field(default_factory=list)
    new: list = field(default_factory=list)
    ok: bool | None = None
    why: str = ""

    @property
    def lines(self) -> list[str]:
        return stderr_lines(self.stderr)

    @property
    def clean(self) -> bool:
        """Exit 2, one line, nothing created, no traceback."""
        return (self.exit == "2" and len(self.lines) == 1 and not self.new
                and "Traceback" not in self.stderr)


def stderr_lines(text: str) -> list[str]:
    """Non-empty stderr lines that are not progress bars (tqdm's ``\\r`` updates split)."""
    out = []
    for line in re.split(r"[\r\n]+", text):
        line = line.strip()
        if line and not ("|" in line and PROGRESS.search(line)):
            out.append(line)
    return out


def cell(text: str, width: int = 110) -> str:
    text = " ".join(str(text).split())
    if len(text) > width:
        text = text[:width - 1] + "…"
    return text.replace("|", "\\|")


def shown(args, prog: str = "mjfuzzy") -> str:
    """A command as typed, long arguments abbreviated."""
    parts = []
    for a in args:
        a = str(a)
        if len(a) > 60:
            a = f"<{len(a)} chars>"
        parts.append(shlex.quote(a))
    return " ".join([prog, *parts]) if prog else " ".join(parts)


def snapshot(folder: Path) -> set[str]:
    """Every path under ``folder``, relative (hidden ones included)."""
    seen = set()
    for root, dirs, files in os.walk(folder):
        rel = Path(root).relative_to(folder)
        for name in dirs + files:
            seen.add(str(rel / name) if str(rel) != "." else name)
    return seen


def created(tmp: Path, before: set[str]) -> list[str]:
    """The paths under ``tmp`` not in ``before``, a new folder standing for its contents
    (shown with a trailing ``/``)."""
    new = sorted(snapshot(tmp) - before)
    top = [p for p in new if not any(p.startswith(q + "/") for q in new)]
    return [p + "/" if (tmp / p).is_dir() else p for p in top]


def digest(path: Path) -> str:
    """A hash of a file's bytes, or of every file's name and bytes under a folder."""
    h = hashlib.sha256()
    paths = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
    for p in paths:
        h.update(str(p.relative_to(path) if p != path else p.name).encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def opens_zarr(path: Path) -> str:
    try:
        import xarray
    except ImportError:
        return "xarray not importable here"
    try:
        ds = xarray.open_zarr(path)
        ds.close()
        return "open_zarr OK"
    except Exception as exc:  # noqa: BLE001 - any failure is the finding
        return f"open_zarr FAILED: {type(exc).__name__}: {exc}"[:100]


def run(args, cwd: Path, timeout: float, **kw) -> tuple[str, str, float]:
    """Run the CLI; (exit or 'timeout', stderr, seconds)."""
    t0 = time.monotonic()
    rc, err = finish(start(args, cwd, **kw), timeout)
    return rc, err, time.monotonic() - t0


def start(args, cwd: Path, **kw) -> subprocess.Popen:
    return subprocess.Popen([*MJFUZZY, *map(str, args)], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True, **kw)


def finish(proc: subprocess.Popen, timeout: float) -> tuple[str, str]:
    try:
        _, err = proc.communicate(timeout=timeout)
        rc = str(proc.returncode)
    except subprocess.TimeoutExpired:
        kill_group(proc)
        _, err = proc.communicate()
        rc = "timeout"
    kill_group(proc)  # workers it left behind, if any
    return rc, err.decode(errors="replace")


def kill_group(proc: subprocess.Popen) -> None:
    """SIGKILL the process group this script started for ``proc`` (its own session)."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)


def wait_for(cond, limit: float, step: float = 0.1) -> bool:
    t0 = time.monotonic()
    while time.monotonic() - t0 < limit:
        if cond():
            return True
        time.sleep(step)
    return False


@contextlib.contextmanager
def folder():
    path = Path(tempfile.mkdtemp(prefix="mjfuzzy-bad-"))
    try:
        yield path
    finally:
        for root, dirs, _ in os.walk(path):
            for d in dirs:
                with contextlib.suppress(OSError):
                    os.chmod(Path(root) / d, 0o755)
        shutil.rmtree(path, ignore_errors=True)


def make(tmp: Path, rel: str, content) -> Path:
    p = tmp / rel
    p.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(content, bytes):
        p.write_bytes(content)
    else:
        p.write_text(content)
    return p


def prepare(tmp: Path, args, timeout: float) -> None:
    rc, err, _ = run(args, tmp, timeout)
    if rc != "0":
        raise RuntimeError(f"setup {shown(args)} exited {rc}: {stderr_lines(err)[-1:]}")


def simple(num, case, args, setup=None, check=None, timeout=300.0, display=None):
    """A case that runs one command: prepare, snapshot, run, compare, check."""
    with folder() as tmp:
        state = setup(tmp) if setup else None
        before = snapshot(tmp)
        rc, err, secs = run(args, tmp, timeout)
        new = created(tmp, before)
        r = Result(num, case, display or shown(args), rc, err, new=new)
        r.left = [*new] + (["TRACEBACK"] if "Traceback" in err else [])
        if check:
            note, ok = check(tmp, rc, err, secs, state)
            r.left.append(note)
            if not ok:
                r.ok, r.why = False, note
        return r


# ---------------------------------------------------------------------------- the cases


def case1(t):
    def setup(tmp):
        make(tmp, "tiny.toml", TINY)
        prepare(tmp, ["sweep", "tiny.toml", "--out", "DIR", "--no-report"], t)
        return digest(tmp / "DIR" / "results.zarr")

    def check(tmp, rc, err, secs, before):
        same = digest(tmp / "DIR" / "results.zarr") == before
        note = opens_zarr(tmp / "DIR" / "results.zarr")
        return f"store {'unchanged' if same else 'CHANGED'}, {note}", same and "OK" in note

    return [simple("1", "run --out onto a sweep's folder",
                   ["run", "pendulum", "--steps", "5", "--out", "DIR"], setup, check, t)]


def case2(t):
    def setup(tmp):
        make(tmp, "tiny.toml", TINY)
        prepare(tmp, ["run", "pendulum", "--steps", "5", "--out", "RUNDIR", "--no-figures"], t)
        return digest(tmp / "RUNDIR")

    def check(tmp, rc, err, secs, before):
        same = digest(tmp / "RUNDIR") == before
        return f"run folder {'unchanged' if same else 'CHANGED'}", same

    return [simple("2", "sweep --out onto a run's folder",
                   ["sweep", "tiny.toml", "--out", "RUNDIR"], setup, check, t)]


def case3(t):
    def setup(tmp):
        make(tmp, "foreign.mp4", b"not mjfuzzy")

    def check(tmp, rc, err, secs, _):
        intact = (tmp / "foreign.mp4").read_bytes() == b"not mjfuzzy"
        names = "--force" in err
        return (f"bytes {'intact' if intact else 'CHANGED'}, "
                f"{'names' if names else 'does NOT name'} --force"), intact and names

    return [simple("3", "video --out onto a foreign .mp4",
                   ["video", "pendulum", "--plant", "analytic", "--steps", "10", "--size",
                    "64x48", "--out", "foreign.mp4"], setup, check, t)]


def case4(t):
    args = ["sweep", "long.toml", "--out", "S", "--no-report"]
    with folder() as tmp:
        make(tmp, "long.toml", LONG)
        before = snapshot(tmp)
        a, b = start(args, tmp), start(args, tmp)
        (ra, ea), (rb, eb) = finish(a, t), finish(b, t)
        new = created(tmp, before)
        exits = sorted([(ra, ea, a.pid, b.pid), (rb, eb, b.pid, a.pid)], key=lambda x: x[0])
        (r0, _, _, _), (r1, e1, _, holder) = exits
        err = e1 if r1 != "0" else eb
        r = Result("4", "two sweeps on one --out at once", "2x " + shown(args),
                   f"{ra}+{rb}", err, new=new)
        named = f"pid {holder}" in err
        r.ok = r0 == "0" and r1 == "2" and len(stderr_lines(err)) == 1 and named
        r.left = [*new, *(["TRACEBACK"] if "Traceback" in ea + eb else []),
                  f"exits {ra}, {rb}; refusal {'names' if named else 'does NOT name'} "
                  f"the holder's pid; {opens_zarr(tmp / 'S' / 'results.zarr')}"]
        r.why = "one runs (exit 0), one refused" if r.ok else "not one 0 and one 2 naming pid"
        return [r]


def case5(t):
    first = ["run", "arm", "--plant", "mujoco", "--steps", "60000", "--monitor", "off",
             "--no-figures", "--out", "o"]
    second = ["run", "pendulum", "--steps", "5", "--no-figures", "--out", "o"]
    rows = []
    for num, extra in (("5a", []), ("5b", ["--wait"])):
        with folder() as tmp:
            before = snapshot(tmp)
            holder = start(first, tmp)
            # the holder's claim: its lock file (in the per-user lock folder), or o itself
            wait_for(lambda: _lock_path(tmp / "o").exists() or (tmp / "o").exists(), 20)
            time.sleep(0.5)
            rc, err, secs = run(second + extra, tmp, t)
            still = holder.poll() is None
            rh, eh = finish(holder, t)
            new = [p for p in created(tmp, before) if p != "o/"]  # o/ is the holder's
            r = Result(num, "second run on a held --out" + (" --wait" if extra else ""),
                       shown(second + extra), rc, err, new=new)
            named = f"pid {holder.pid}" in err
            note = (f"holder (arm, 60000 steps) exit {rh}; "
                    f"{'names' if named else 'does NOT name'} its pid")
            if extra:
                note += f"; waited {secs:.1f} s, holder {'still ran' if still else 'had ended'}"
                r.ok = rc == "0" and named and not still
                r.why = "waits, then runs (exit 0)" if r.ok else "did not wait and run"
            elif not named:
                r.ok, r.why = False, "does not name the holder's pid"
            r.left = [*new, *(["TRACEBACK"] if "Traceback" in err + eh else []), note]
            rows.append(r)
    return rows


def interrupt(num, case, args, t, setup, ready, after: float, check):
    """Start ``args`` in its own session, SIGINT the group once ``ready(tmp)`` + ``after``."""
    with folder() as tmp:
        setup(tmp)
        before = snapshot(tmp)
        t0 = time.monotonic()
        proc = start(args, tmp)
        got = wait_for(lambda: ready(tmp, t0) or proc.poll() is not None, 120)
        time.sleep(after)
        alive = proc.poll() is None
        if alive:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGINT)
        rc, err = finish(proc, t)
        new = created(tmp, before)
        r = Result(num, case, shown(args) + " + Ctrl-C", rc, err, new=new)
        note, ok = check(tmp, rc, err)
        if not (got and alive):
            note += "; it ended before the Ctrl-C"
            ok = False
        r.ok = ok and rc == "130" and len(stderr_lines(err)) == 1
        r.why = "exit 130, one line" if r.ok else note
        r.left = [*new, *(["TRACEBACK"] if "Traceback" in err else []), note]
        return r


def case6(t):
    def check(tmp, rc, err):
        store = tmp / "out" / "sweep-tiny_long" / "results.zarr"
        return f"interrupted ~8 s in; partial store: {opens_zarr(store)}", True

    return [interrupt("6", "Ctrl-C on a 2-worker sweep",
                      ["sweep", "tiny_long.toml", "--workers", "2", "--no-report"], t,
                      lambda tmp: make(tmp, "tiny_long.toml", TINY_LONG),
                      lambda tmp, t0: time.monotonic() - t0 > 8, 0.0, check)]


def case27(t):
    run_dir = "out/pendulum-analytic"

    def check(tmp, rc, err):
        exists = (tmp / run_dir / "summary.json").exists()
        says = "interrupted; nothing was left" in err  # not "nothing else was left"
        bad = exists and says
        return (f"run folder {'exists' if exists else 'absent'}; message "
                f"{'SAYS' if says else 'does not say'} 'nothing was left'"), not bad

    return [interrupt("27", "Ctrl-C while rendering a run's video",
                      ["run", "pendulum", "--video", "--steps", "3000"], t, lambda tmp: None,
                      lambda tmp, t0: (tmp / run_dir / "summary.json").exists(), 2.0, check)]


def mjcf(tmp, timestep="0.002", extra="", name="m.xml"):
    return make(tmp, name, MJCF.format(timestep=timestep, extra=extra))


def case7(t):
    rows = []
    for num, ts in (("7a", "0"), ("7b", "-0.002")):
        rows.append(simple(num, f'MJCF timestep="{ts}"',
                           ["run", "pendulum", *mjcf_flags()],
                           lambda tmp, ts=ts: mjcf(tmp, ts), timeout=t))
    return rows


def case8(t):
    def bad(name):
        return lambda tmp: make(tmp, name, NOT_UTF8)

    return [
        simple("8a", "plant spec JSON not UTF-8",
               ["run", "pendulum", "--plant", "mjcf", "--plant-spec", "bad.json"],
               bad("bad.json"), timeout=t),
        simple("8b", "scenario file not UTF-8", ["run", "bad.toml"], bad("bad.toml"), timeout=t),
        simple("8c", "sweep file not UTF-8", ["sweep", "bad.toml"], bad("bad.toml"), timeout=t),
    ]


def case10(t):
    long_part = "a" * 300
    deep = "/".join(f"{i:02d}" + "b" * 198 for i in range(25))
    return [
        simple("10a", "--out with a 300-char component",
               ["run", "pendulum", "--steps", "5", "--out", long_part], timeout=t,
               display=shown(["run", "pendulum", "--steps", "5", "--out"]) + " <300 x a>"),
        simple("10b", "--out a 5000-char path",
               ["run", "pendulum", "--steps", "5", "--out", deep], timeout=t,
               display=shown(["run", "pendulum", "--steps", "5", "--out"])
               + " <25 x 200-char components>"),
    ]


def case11(t):
    return [
        simple("11a", "a directory as the scenario", ["run", "somedir/"],
               lambda tmp: (tmp / "somedir").mkdir(), timeout=t),
        simple("11b", "a directory named .toml as the scenario", ["run", "somedir.toml"],
               lambda tmp: (tmp / "somedir.toml").mkdir(), timeout=t),
    ]


def timed(limit):
    def check(tmp, rc, err, secs, _):
        return f"{secs:.1f} s", secs < limit
    return check


def tiny_with(text):
    return lambda tmp: make(tmp, "s.toml", text)


def case16(t):
    grid = """name = "huge"
scenario = "pendulum"
steps = 20
seeds = 1
[axes]
m = { linspace = [1.0, 4.0, 1000] }
M = { linspace = [4.0, 16.0, 1000] }
noise = { linspace = [0.0, 0.01, 1000] }
u_max = { linspace = [10.0, 1000.0, 1000] }
"""

    def check(tmp, rc, err, secs, _):
        named = "--max-cells" in err
        return (f"{secs:.1f} s; {'names' if named else 'does NOT name'} --max-cells",
                named and secs < 30)

    return [simple("16", "a grid of 1e12 cells", ["sweep", "s.toml"], tiny_with(grid), check, t)]


def case20(t):
    def check(what):
        return lambda tmp, rc, err, secs, _: (
            f"{secs:.1f} s; {what} {'CREATED' if (tmp / 'out').exists() else 'not created'}",
            not (tmp / "out").exists())

    return [
        simple("20a", "run --video --size 641x481",
               ["run", "pendulum", "--video", "--size", "641x481", "--steps", "5"],
               check=check("out/"), timeout=t),
        simple("20b", "compare --video --size 641x481",
               ["compare", "pendulum", "--video", "--size", "641x481", "--steps", "5"],
               check=check("out/ (compare folder)"), timeout=t),
    ]


def case22(t):
    def spec(body):
        return lambda tmp: (mjcf(tmp), make(tmp, "spec.json",
                                            '{"xml": "m.xml", "actuators": ["motor"], ' + body))

    flags = ["run", "pendulum", "--plant", "mjcf", "--plant-spec", "spec.json",
             "--no-schedule", "--steps", "5"]
    return [
        simple("22a", 'plant spec "substeps": 0', flags,
               spec('"joints": ["hinge"], "substeps": 0}'), timeout=t),
        simple("22b", 'plant spec "dt": NaN', flags,
               spec('"joints": ["hinge"], "dt": NaN}'), timeout=t),
        simple("22c", "plant spec with repeated joints", flags,
               spec('"joints": ["hinge", "hinge"]}'), timeout=t),
    ]


def case24(t):
    bodies = "".join(f'\n    <body name="b{i}" pos="{i * 0.001:.3f} 2 0">'
                     f'<geom type="sphere" size="0.001" mass="0.001"/></body>'
                     for i in range(20000))

    def check(tmp, rc, err, secs, _):
        n = len(err.encode())
        return f"stderr {n} bytes", n < 2000

    return [simple("24", "unknown --mass body, 20000 bodies",
                   ["run", "pendulum", *mjcf_flags(), "--mass", "m=nosuch"],
                   lambda tmp: mjcf(tmp, extra=bodies), check, t)]


def case25(t):
    root = os.geteuid() == 0

    def setup(tmp):
        make(tmp, "tiny.toml", TINY)
        prepare(tmp, ["sweep", "tiny.toml", "--out", "DIR"], t)  # with its report
        os.chmod(tmp / "DIR", 0o555)
        return digest(tmp / "DIR" / "results.zarr")

    def check(tmp, rc, err, secs, before):
        same = digest(tmp / "DIR" / "results.zarr") == before
        if root:
            return ("not testable as root (chmod 555 does not block root's writes); "
                    f"store {'unchanged' if same else 'CHANGED'}"), True
        return f"store {'unchanged' if same else 'CHANGED'}", same

    r = simple("25", "sweep-report on a read-only sweep", ["sweep-report", "DIR"], setup,
               check, t)
    if root:
        r.ok, r.why = None, "not testable as root"
    return [r]


def case26(t, remaining):
    rows = []
    for num, cmd in (("26a", "robots"), ("26b", "beyond")):
        left = remaining()
        if left < 60:
            rows.append(Result(num, f"plain `{cmd}`: pinned?", shown([cmd]), "-", "",
                               left=["skipped: slow (time budget spent)"], ok=None,
                               why="skipped"))
            continue
        with folder() as tmp:
            before = snapshot(tmp)
            rc, err, secs = run([cmd, "--out", "R"], tmp, min(t, left))
            text = " ".join(p.read_text(errors="replace") for p in (tmp / "R").glob("*.md"))
            says = ("not pinned" if "not pinned" in text else
                    "pinned" if "pinned" in text else "neither pinned nor not pinned")
            r = Result(num, f"plain `{cmd}`: pinned?", shown([cmd, "--out", "R"]), rc, err,
                       new=created(tmp, before), ok=rc == "0" and says == "not pinned")
            r.left = [*r.new, f"{secs:.0f} s; its markdown says: {says}"]
            r.why = f"says {says}" if rc == "0" else f"exit {rc}"
            rows.append(r)
    return rows


def cases(t):
    """The (number, maker) list; a maker returns the rows of its case."""
    run_pendulum = ["run", "pendulum", "--steps", "5"]
    return [
        ("1", lambda: case1(t)),
        ("2", lambda: case2(t)),
        ("3", lambda: case3(t)),
        ("4", lambda: case4(t)),
        ("5", lambda: case5(t)),
        ("6", lambda: case6(t)),
        ("7", lambda: case7(t)),
        ("8", lambda: case8(t)),
        ("9", lambda: [simple("9", "negative seed", ["run", "pendulum", "--seed", "-1"],
                              timeout=t)]),
        ("10", lambda: case10(t)),
        ("11", lambda: case11(t)),
        ("12", lambda: [simple(f"12{s}", f"--steps {n}", ["run", "pendulum", "--steps", n],
                               check=timed(30), timeout=t)
                        for s, n in (("a", "100000000000"), ("b", "50000000"))]),
        ("13", lambda: [simple("13", "sweep seeds = 1e9", ["sweep", "s.toml"],
                               tiny_with(TINY.replace("seeds = 1", "seeds = 1000000000")),
                               timed(30), t)]),
        ("14", lambda: [simple(f"14{s}", f"--scheduler {shlex.quote(v)}",
                               ["sweep", "tiny.toml", "--scheduler", v],
                               lambda tmp: make(tmp, "tiny.toml", TINY), timeout=t)
                        for s, v in (("a", "not a url"), ("b", ""))]),
        ("15", lambda: [simple("15", "--episodes 1e9",
                               ["run", "pendulum", "--episodes", "1000000000"],
                               check=timed(30), timeout=t)]),
        ("16", lambda: case16(t)),
        ("17", lambda: [simple(f"17{s}", f"{flag} without --plant mjcf",
                               [*run_pendulum, flag, value], timeout=t)
                        for s, flag, value in (("a", "--te", "0.02"), ("b", "--substeps", "2"),
                                               ("c", "--integrator", "RK4"),
                                               ("d", "--mass", "m=pole"))]),
        ("18", lambda: [simple("18", "--x0-spread without --episodes",
                               [*run_pendulum, "--x0-spread", "0.1"], timeout=t)]),
        ("19", lambda: [simple("19", "--out ''", [*run_pendulum, "--out", ""], timeout=t)]),
        ("20", lambda: case20(t)),
        ("21", lambda: [simple("21", "--joints hinge:nan",
                               ["run", "pendulum", *mjcf_flags("hinge:nan")],
                               lambda tmp: mjcf(tmp), timeout=t)]),
        ("22", lambda: case22(t)),
        ("23", lambda: [simple("23", "--mjcf a folder",
                               ["run", "pendulum", *mjcf_flags(mjcf="SOMEDIR")],
                               lambda tmp: (tmp / "SOMEDIR").mkdir(), timeout=t)]),
        ("24", lambda: case24(t)),
        ("25", lambda: case25(t)),
        ("27", lambda: case27(t)),
    ]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timeout", type=float, default=300.0, help="seconds per command")
    ap.add_argument("--budget", type=float, default=600.0,
                    help="total seconds; case 26 (slow) is skipped past it")
    ap.add_argument("--only", default="", help="comma-separated case numbers")
    ap.add_argument("--hostile", action="store_true",
                    help="also run the hostile cases (benchmarks/hostile_*.py)")
    ap.add_argument("--before", help="with --hostile: an older checkout to compare with")
    opts = ap.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    only = {s.strip() for s in opts.only.split(",") if s.strip()}
    t0 = time.monotonic()

    print(f"mjfuzzy bad inputs: {shown(MJFUZZY, prog='')}, {os.cpu_count()} CPUs\n")
    print("| # | case | command | exit | stderr lines | first stderr line | left behind |")
    print("|---|---|---|---|---|---|---|")
    rows = []
    makers = cases(opts.timeout) + [
        ("26", lambda: case26(opts.timeout, lambda: opts.budget - (time.monotonic() - t0)))]
    for num, maker in makers:
        if only and num not in only:
            continue
        try:
            got = maker()
        except Exception as exc:  # noqa: BLE001 - a broken setup is a row, not a stop
            got = [Result(num, "setup failed", "-", "-", "", left=[f"{exc}"[:200]], ok=False,
                          why="setup failed")]
        for r in got:
            lines = r.lines
            left = "; ".join(r.left) if r.left else "nothing"
            if not r.new and r.left and not left.startswith("nothing"):
                left = "nothing; " + left
            print(f"| {r.num} | {cell(r.case, 60)} | `{cell(r.cmd, 150)}` | {r.exit} | "
                  f"{len(lines)} | {cell(lines[0]) if lines else ''} | {cell(left, 300)} |",
                  flush=True)
            rows.append(r)

    good = [r for r in rows if r.clean and r.ok is not False]
    others = []
    for r in rows:
        if r in good:
            continue
        if r.why:
            why = r.why
        else:
            bits = []
            if r.exit != "2":
                bits.append(f"exit {r.exit}")
            if len(r.lines) != 1:
                bits.append(f"{len(r.lines)} lines")
            if r.new:
                bits.append("left " + ", ".join(r.new[:3]))
            if "Traceback" in r.stderr:
                bits.append("traceback")
            why = ", ".join(bits)
        tag = "expected" if r.ok else "UNEXPECTED" if r.ok is False or not r.why else "n/a"
        others.append(f"{r.num} ({why}; {tag})")
    print(f"\n{len(rows)} cases: {len(good)} exit 2 with one line and nothing left; "
          f"the others: {', '.join(others) or 'none'} ({time.monotonic() - t0:.0f} s)")
    if opts.hostile:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        import hostile  # noqa: PLC0415 - the sibling script, only when asked for

        print()
        return hostile.main(["--before", opts.before] if opts.before else [])
    return 0


if __name__ == "__main__":
    sys.exit(main())
