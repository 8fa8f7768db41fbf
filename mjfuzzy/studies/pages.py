"""Generated pages: the versions behind them, and a fresh page held against a committed one
for what it publishes as reproducible.

A page that ``--update-docs`` writes (``docs/findings.md``, ``docs/beyond.md``,
``docs/robots.md``, the sweep reports) publishes three kinds of figure:

* **exact content**: words, verdicts, statuses and every integer (settle steps, counts,
  percentages, limits). A fresh run on any machine prints the same;
* **decimals** (a point or an exponent: ``0.179``, ``3.1e+04``): the rounding of a value
  that a last-bit change moves by far less than the digits shown. Two pages agree when they
  differ by at most one unit of the last digit printed (``1.2e+04`` and ``1.3e+04`` do:
  12489 and 12552, measured with the arm's initial estimates moved by one ulp);
* **orders of magnitude** (``~10^2``, :func:`magnitude`): a figure that a last-bit change
  moves by more than its digits (a feasibility problem's solution, a run that amplifies
  rounding). Two pages agree when the exponents differ by at most one. The exact value is
  in the run's own files.

The line that names the versions (:func:`provenance`, starting with :data:`MADE_WITH`) is
not compared: :func:`page_differences` reports it as the context of a difference.
"""

from __future__ import annotations

import math
import platform
import re
from importlib import metadata

from .._version import __version__
from .numerics import describe_pinning

__all__ = ["MADE_WITH", "KEY_PACKAGES", "provenance", "magnitude", "page_differences",
           "stale_page_message"]

#: How the provenance line of a generated page starts.
MADE_WITH = "Made with "

#: The packages whose versions can move a published figure (the solver, the physics, the
#: numerics), in the order the provenance line names them.
KEY_PACKAGES = ("numpy", "scipy", "mujoco", "numba", "cvxpy", "clarabel", "scs", "control")

# A figure: an optional "~10^" magnitude, or a number not glued to a word or another number
# ("x1.5", "A21", "G_12" stay text), with its decimals and exponent.
_FIGURE = re.compile(r"~10\^(?P<exp>[-+]?\d+)"
                     r"|(?<![\w.^])(?P<num>[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?)"
                     r"(?![\w.])")


def _cpu() -> str:
    """The CPU's model name where Linux says it, else the machine type."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return " ".join(line.split(":", 1)[1].split())
    except OSError:
        pass
    return platform.processor() or platform.machine()


def provenance() -> str:
    """One line for a page's header: mjfuzzy's version, :data:`KEY_PACKAGES`' versions, the
    floating-point path and the CPU it ran on."""
    versions = []
    for name in KEY_PACKAGES:
        try:
            versions.append(f"{name} {metadata.version(name)}")
        except metadata.PackageNotFoundError:
            versions.append(f"{name} (not installed)")
    return (f"{MADE_WITH}mjfuzzy {__version__} ({', '.join(versions)}; Python "
            f"{platform.python_version()}) on {describe_pinning()}, CPU: {_cpu()}.")


def magnitude(value: float) -> str:
    """``value`` as an order of magnitude, ``~10^k`` with k = round(log10 abs(value)): how a
    page publishes a figure that a last-bit change moves (:mod:`mjfuzzy.studies.pages`)."""
    v = abs(float(value))
    if not math.isfinite(v):
        return "non-finite"
    if v == 0:
        return "0"
    return f"~10^{round(math.log10(v))}"


def _unit(text: str) -> float:
    """One unit of the last digit printed in ``text`` (0 for an integer: compared exactly)."""
    mant, _, exp = text.lower().partition("e")
    if "." not in mant and not exp:
        return 0.0
    decimals = len(mant.split(".", 1)[1]) if "." in mant else 0
    return 10.0 ** (int(exp or 0) - decimals)


def _split(line: str):
    """``line`` as its text with every figure replaced by a marker, and the figures."""
    figures = []

    def keep(m):
        figures.append(m)
        return "\0"

    return _FIGURE.sub(keep, line), figures


def _where(line: str, title: str | None, header: list[str] | None, col: int | None) -> str:
    """Names a place on a page: a table's row (its first two cells) and column, or the bold
    title of the paragraph."""
    if col is not None and line.startswith("|"):
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        name = header[col] if header and col < len(header) else f"column {col + 1}"
        return f"row '{' | '.join(cells[:2])}', column '{name}'"
    return f"'{title}'" if title else f"'{line[:60]}'"


def _decade(m) -> int:
    """A matched figure's order of magnitude: a ``~10^k``'s k, or a number's
    round(log10 abs(value)) (0 for zero)."""
    if m["exp"] is not None:
        return int(m["exp"])
    return round(math.log10(abs(float(m["num"])) or 1))


def _differs(a, b) -> bool:
    """Whether two matched figures differ beyond what the page promises (module docstring)."""
    if a["exp"] is not None or b["exp"] is not None:  # a magnitude on either side
        return abs(_decade(a) - _decade(b)) > 1
    unit = max(_unit(a["num"]), _unit(b["num"]))
    if unit == 0:
        return a["num"] != b["num"]
    return abs(float(a["num"]) - float(b["num"])) > unit * (1 + 1e-9)


def page_differences(fresh: str, committed: str) -> list[str]:
    """What a freshly generated page says differently from the committed one, beyond the
    tolerances of :mod:`mjfuzzy.studies.pages`: one line per difference, naming the row
    and column of a table or the paragraph, with both values. Provenance lines
    (:data:`MADE_WITH`) are not compared."""
    def lines(text):
        return [ln for ln in text.splitlines() if not ln.startswith(MADE_WITH)]

    a, b = lines(fresh), lines(committed)
    out = []
    if len(a) != len(b):
        out.append(f"the page has {len(a)} lines, the committed one {len(b)}")
    header = title = None
    for la, lb in zip(a, b, strict=False):
        if la.startswith("|") and not la.startswith("|---") and header is None:
            header = [c.strip() for c in la.strip().strip("|").split("|")]
        elif not la.startswith("|"):
            header = None
        m = re.match(r"^-?\s*\*\*(.+?)\*\*", la)
        if m or (la and not la.startswith("|")):
            title = m.group(1) if m else la[:60]
        ta, fa = _split(la)
        tb, fb = _split(lb)
        if ta != tb or len(fa) != len(fb):
            out.append(f"{_where(la, title, None, None)}: the text differs: {la.strip()!r} "
                       f"against the committed {lb.strip()!r}")
            continue
        for x, y in zip(fa, fb, strict=True):
            if _differs(x, y):
                col = la[: x.start()].count("|") - 1 if la.startswith("|") else None
                out.append(f"{_where(la, title, header, col)}: {x.group(0)} against the "
                           f"committed {y.group(0)}")
    return out


def stale_page_message(page: str, command: str, differences: list[str], fresh: str = "",
                       committed: str = "") -> str:
    """The failure message of a regeneration test: what moved, the versions of both pages,
    and when regenerating is right."""
    made = [ln for text in (fresh, committed) for ln in text.splitlines()
            if ln.startswith(MADE_WITH)]
    versions = ""
    if len(made) == 2 and made[0] != made[1]:
        versions = f"\nthis run: {made[0]}\nthe page: {made[1]}"
    return (f"{page} is not what `{command}` publishes now ({len(differences)} "
            "difference(s); integers and text compared exactly, decimals within one unit "
            "of their last digit, ~10^k within a decade):\n  " + "\n  ".join(differences)
            + versions + f"\nRegenerate it (`{command} --update-docs`) only if this change "
            "is meant (a fix or a deliberate change of behaviour, said in the CHANGELOG); "
            "if it is not, the change under test moved a published result.")
