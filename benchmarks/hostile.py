"""Check: the hostile cases of issue 31 (a shared machine, files from elsewhere), before
and after.

Each topic's cases live in ``benchmarks/hostile_<topic>.py`` as ``CASES``, a list of
:class:`Case`. Every case runs ``python -m mjfuzzy.cli`` in a fresh temporary folder of its
own, once with this checkout on ``PYTHONPATH`` ("after") and, with ``--before DIR``, once
with an older checkout there ("before"). Prints one markdown row per case::

    | # | topic | case | before | after | met |

where a column reads ``exit N, k line(s): first stderr line`` (``TRACEBACK`` where stderr
holds one, then what the case's own check found) and ``met`` says whether "after" meets the
case's expectation (its exit, one stderr line unless it says otherwise, no traceback, its
check). A summary line ends the output; the exit status is 1 where a case is not met.

    python benchmarks/hostile.py [--before DIR] [--topic locks,sweep] [--only TEXT]
                                 [--jobs 2] [--timeout 120]

Cases that need what the machine lacks (root, a second user, a tmpfs) say so in the row
and count as skipped.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import importlib.util
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
PROGRESS = re.compile(r"\d+%\||[a-z]+/s\]|\ds/[a-z]+\]")


@dataclass
class Outcome:
    """What one command did.

    Attributes
    ----------
    exit : str
        The exit status, ``timeout`` when it had to be killed, or ``-N`` for signal N.
    stderr, stdout : str
        Its streams (decoded, errors replaced).
    secs : float
        Wall time.
    new : list of str
        What it created in its folder (the case's own inputs excluded).
    note : str
        What the case's check found (empty: nothing wrong).
    """

    exit: str
    stderr: str = ""
    stdout: str = ""
    secs: float = 0.0
    new: list = field(default_factory=list)
    note: str = ""

    @property
    def lines(self) -> list[str]:
        """Non-empty stderr lines that are not progress bars."""
        out = []
        for line in re.split(r"[\r\n]+", self.stderr):
            line = line.strip()
            if line and not ("|" in line and PROGRESS.search(line)):
                out.append(line)
        return out

    def shown(self, width: int = 150) -> str:
        lines = self.lines
        text = f"exit {self.exit}, {len(lines)} line(s)"
        if lines:
            first = " ".join(lines[0].split())
            text += ": " + (first if len(first) <= width else first[:width - 1] + "…")
        if "Traceback" in self.stderr:
            text += " TRACEBACK"
        if self.note:
            text += f" [{self.note}]"
        return text.replace("|", "\\|")


@dataclass
class Case:
    """One hostile input or fault.

    Attributes
    ----------
    name : str
        What is tried (the table's case column).
    args : list or callable
        The CLI arguments after ``mjfuzzy``, or ``args(tmp) -> list``; ``{tmp}`` in a
        string is replaced by the case's folder.
    setup : callable, optional
        ``setup(tmp) -> state``: make the inputs in ``tmp`` (called once per version, in a
        fresh folder).
    expect : int
        The exit status wanted (2 for a refusal, 130 for Ctrl-C, 0 for a run that works).
    lines : int or None
        The stderr lines wanted (None: any number).
    check : callable, optional
        ``check(tmp, outcome, state) -> str | None``: a problem left (a victim file
        changed, a store lost), or None.
    env : dict
        Extra environment (values may hold ``{tmp}``); a value None removes the variable.
    stdin : bytes, optional
        Fed to the command (default: nothing, closed).
    timeout : float
        Seconds before the command is killed (the row then reads ``timeout``).
    interrupt : str, float or None
        Send SIGINT after this many seconds, or once this regex shows on stderr.
    runner : callable, optional
        ``runner(case, tmp, cmd, env) -> Outcome``: the whole run, where the default
        cannot do it (a second user, a closed stdout, a signal at a chosen moment).
    needs : callable, optional
        ``needs() -> str | None``: why the machine cannot run the case (skipped), or None.
    """

    name: str
    args: list | Callable = field(default_factory=list)
    setup: Callable | None = None
    expect: int = 2
    lines: int | None = 1
    check: Callable | None = None
    env: dict = field(default_factory=dict)
    stdin: bytes | None = None
    timeout: float = 120.0
    interrupt: str | float | None = None
    runner: Callable | None = None
    needs: Callable | None = None
    topic: str = ""

    def met(self, o: Outcome) -> bool:
        """Whether an outcome meets the expectation."""
        return (o.exit == str(self.expect) and "Traceback" not in o.stderr and not o.note
                and (self.lines is None or len(o.lines) == self.lines))


def _fill(value, tmp: Path):
    return value.replace("{tmp}", str(tmp)) if isinstance(value, str) else value


def snapshot(folder: Path) -> set[str]:
    """Every path under ``folder``, relative (hidden ones included)."""
    seen = set()
    for root, dirs, files in os.walk(folder):
        rel = Path(root).relative_to(folder)
        for name in dirs + files:
            seen.add(name if str(rel) == "." else str(rel / name))
    return seen


def command(checkout: Path) -> tuple[list[str], dict]:
    """The CLI of ``checkout`` and the environment that makes it the one imported."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(checkout), env.get("PYTHONPATH", "")]).strip(
        os.pathsep)
    env.setdefault("MUJOCO_GL", "egl")
    return [sys.executable, "-m", "mjfuzzy.cli"], env


def default_runner(case: Case, tmp: Path, cmd: list[str], env: dict) -> Outcome:
    """Run ``cmd + args`` in ``tmp``; SIGINT per ``case.interrupt``; kill at the timeout."""
    args = case.args(tmp) if callable(case.args) else case.args
    argv = [*cmd, *(str(_fill(a, tmp)) for a in args)]
    t0 = time.monotonic()
    err_path = tmp.parent / (tmp.name + ".stderr")
    with open(err_path, "w+b") as err:
        proc = subprocess.Popen(argv, cwd=tmp, env=env, stdout=subprocess.PIPE, stderr=err,
                                stdin=subprocess.PIPE if case.stdin is not None
                                else subprocess.DEVNULL, start_new_session=True)
        if case.interrupt is not None:
            _interrupt(proc, case.interrupt, err_path, case.timeout)
        try:
            out, _ = proc.communicate(case.stdin, timeout=case.timeout)
            rc = str(proc.returncode)
        except subprocess.TimeoutExpired:
            kill_group(proc)
            out, _ = proc.communicate()
            rc = "timeout"
        kill_group(proc)
        err.seek(0)
        stderr = err.read().decode(errors="replace")
    return Outcome(rc, stderr, out.decode(errors="replace"), time.monotonic() - t0)


def _interrupt(proc, when, err_path: Path, limit: float) -> None:
    t0 = time.monotonic()
    if isinstance(when, (int, float)):
        time.sleep(when)
    else:
        pattern = re.compile(when)
        while time.monotonic() - t0 < limit and proc.poll() is None:
            if pattern.search(err_path.read_text(errors="replace")):
                break
            time.sleep(0.05)
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)


def kill_group(proc: subprocess.Popen) -> None:
    """SIGKILL what is left of the process group started for ``proc``."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def run_case(case: Case, checkout: Path) -> Outcome:
    """One case against one checkout, in a fresh folder removed afterwards."""
    why = case.needs() if case.needs else None
    if why:
        return Outcome("skipped", note=why)
    cmd, env = command(checkout)
    for k, v in case.env.items():
        if v is None:
            env.pop(k, None)
        else:
            env[k] = _fill(v, Path("."))
    base = Path(tempfile.mkdtemp(prefix="mjfuzzy-hostile-"))
    tmp = base / "case"
    tmp.mkdir()
    os.chmod(base, 0o755)  # a second user may need to reach into it
    try:
        env = {k: _fill(v, tmp) for k, v in env.items()}
        state = case.setup(tmp) if case.setup else None
        before = snapshot(tmp)
        o = (case.runner or default_runner)(case, tmp, cmd, env)
        new = sorted(snapshot(tmp) - before)
        o.new = [p for p in new if not any(p.startswith(q + "/") for q in new)]
        if case.check and o.exit != "skipped":
            o.note = case.check(tmp, o, state) or ""
        return o
    except Exception as exc:  # noqa: BLE001 - a broken case is a row, not a stop
        return Outcome("error", note=f"the case itself failed: {type(exc).__name__}: {exc}")
    finally:
        subprocess.run(["rm", "-rf", str(base)], check=False)


def load_cases(topics: set[str]) -> list[Case]:
    """Every ``CASES`` of ``benchmarks/hostile_<topic>.py`` (those in ``topics`` if any)."""
    cases = []
    for path in sorted(HERE.glob("hostile_*.py")):
        topic = path.stem[len("hostile_"):]
        if topics and topic not in topics:
            continue
        spec = importlib.util.spec_from_file_location(f"hostile_{topic}", path)
        mod = importlib.util.module_from_spec(spec)
        sys.path.insert(0, str(HERE))
        try:
            spec.loader.exec_module(mod)
        finally:
            sys.path.remove(str(HERE))
        cases += [dataclasses.replace(c, topic=topic) for c in mod.CASES]
    return cases


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", type=Path, help="an older checkout to run the cases on too")
    ap.add_argument("--topic", default="", help="comma-separated topics (file suffixes)")
    ap.add_argument("--only", default="", help="cases whose name holds this text")
    ap.add_argument("--jobs", type=int, default=2, help="cases run at once (default 2)")
    ap.add_argument("--timeout", type=float, help="seconds per command (default: each case's)")
    opts = ap.parse_args(argv)
    topics = {t.strip() for t in opts.topic.split(",") if t.strip()}
    cases = [c for c in load_cases(topics) if opts.only.lower() in c.name.lower()]
    if opts.timeout:
        cases = [dataclasses.replace(c, timeout=opts.timeout) for c in cases]
    t0 = time.monotonic()
    print(f"mjfuzzy hostile cases: {len(cases)}, after = {REPO}"
          + (f", before = {opts.before}" if opts.before else "") + f", {os.cpu_count()} CPUs\n")
    print("| # | topic | case | before | after | met |\n|---|---|---|---|---|---|")

    def both(case):
        before = run_case(case, opts.before) if opts.before else None
        return before, run_case(case, REPO)

    met = skipped = was = 0
    with concurrent.futures.ThreadPoolExecutor(max(1, opts.jobs)) as pool:
        results = pool.map(both, cases)
        for i, (case, (before, after)) in enumerate(zip(cases, results, strict=True), 1):
            ok = case.met(after)
            skip = after.exit == "skipped"
            met += ok
            skipped += skip
            was += bool(before and case.met(before))
            name = case.name.replace("|", "\\|")
            print(f"| {i} | {case.topic} | {name} | {before.shown() if before else ''} | "
                  f"{after.shown()} | {'skipped' if skip else 'yes' if ok else 'NO'} |",
                  flush=True)
    missed = len(cases) - met - skipped
    print(f"\n{len(cases)} cases: {met} met after, {missed} not met, {skipped} skipped"
          + (f"; {was} met before" if opts.before else "")
          + f" ({time.monotonic() - t0:.0f} s)")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
