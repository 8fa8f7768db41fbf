"""When a run counts as settled: the band, its norm and how long the state must hold.

One definition, used by every metric (single runs, batches, sweeps, the findings):

* the band is ``|x(k)| <= tol``, with ``|.|`` the ``norm`` (``"max"``: the largest
  entry; ``"2"``: the Euclidean norm) and ``tol`` the given number times ``|x(0)|``
  (``scale = "x0"``) or the number itself (``scale = "absolute"``);
* the settle step is the first k after which x stays in the band to the end of the run;
* the run is *settled* only if it stays there for at least ``hold`` samples (k = settle
  step .. N). A run that enters the band for good but ends sooner is reported as
  *entered* the band (its entry step and how many samples it held), not as settled.

The default, :data:`DEFAULT`, is 2% of ``max_i |x_i(0)|`` in the max-norm held for 10
samples (0.1 s at Te = 0.01 s). Velocities count like positions: a start at 40 rad/s
gives a band of 0.8 in every entry, so a scenario that starts fast should give
``scale = "absolute"``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..errors import ConfigError

__all__ = ["Settle", "DEFAULT", "settle_from", "NORMS", "SCALES"]

NORMS = ("max", "2")
SCALES = ("x0", "absolute")

#: The band when x(0) = 0 and ``scale = "x0"`` (no start to scale by).
ZERO_START_TOL = 1e-3


@dataclass(frozen=True)
class Settle:
    """The settle definition (see the module docstring).

    Parameters
    ----------
    tol : float
        The band: a fraction of ``|x(0)|`` (``scale = "x0"``) or an absolute size.
    norm : {"max", "2"}
    scale : {"x0", "absolute"}
    hold : int
        Samples the state must stay in the band (>= 1; 1: entering at the last sample
        counts, the rule before this option existed).
    """

    tol: float = 0.02
    norm: str = "max"
    scale: str = "x0"
    hold: int = 10

    def __post_init__(self):
        if isinstance(self.tol, bool) or not (np.isfinite(self.tol) and self.tol > 0):
            raise ConfigError(f"settle tol must be a finite number > 0; got {self.tol!r}")
        if self.norm not in NORMS:
            raise ConfigError(f"settle norm must be one of {list(NORMS)}; got {self.norm!r}")
        if self.scale not in SCALES:
            raise ConfigError(f"settle scale must be 'x0' (tol times |x(0)|) or 'absolute'; "
                              f"got {self.scale!r}")
        if isinstance(self.hold, bool) or not isinstance(self.hold, (int, np.integer)) \
                or self.hold < 1:
            raise ConfigError(f"settle hold must be a whole number of samples >= 1; got "
                              f"{self.hold!r}")

    def size(self, x) -> np.ndarray:
        """``|x|`` in this norm over the last axis."""
        x = np.abs(np.asarray(x, float))
        return np.max(x, axis=-1) if self.norm == "max" else np.sqrt(np.sum(x * x, axis=-1))

    def band(self, x0) -> float:
        """The band's size for a run starting at ``x0``."""
        if self.scale == "absolute":
            return float(self.tol)
        s = float(self.size(x0))
        return self.tol * s if s > 0 else ZERO_START_TOL

    def entered(self, x, band: float) -> int | None:
        """First step after which ``|x| <= band`` to the end, or None."""
        inside = self.size(x) <= band
        if not inside.size or not inside[-1]:
            return None
        outside = np.nonzero(~inside)[0]
        return 0 if outside.size == 0 else int(outside[-1] + 1)

    def judge(self, x) -> dict:
        """``{"band", "entered", "held", "settle_step"}`` of the finite states ``x``
        (N+1, n): ``settle_step`` is ``entered`` where the run held ``hold`` samples,
        else None."""
        x = np.asarray(x, float)
        band = self.band(x[0]) if len(x) else float(self.tol)
        k = self.entered(x, band) if len(x) else None
        held = 0 if k is None else len(x) - k
        return {"band": band, "entered": k, "held": held,
                "settle_step": k if k is not None and held >= self.hold else None}

    def describe(self) -> dict:
        """JSON-ready."""
        return asdict(self)


DEFAULT = Settle()


def settle_from(table, where: str = "settle") -> Settle:
    """A :class:`Settle` from a file's table (``{ tol, norm, scale, hold }``; missing keys
    take :data:`DEFAULT`'s) or a saved run's config (None: the default)."""
    if table is None:
        return DEFAULT
    if isinstance(table, Settle):
        return table
    if not isinstance(table, dict):
        raise ConfigError(f"{where} must be a table like {{ tol = 0.02, norm = \"max\", scale "
                          f"= \"x0\", hold = 10 }}; got {table!r}")
    unknown = sorted(set(table) - {"tol", "norm", "scale", "hold"})
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown}; known: ['hold', 'norm', "
                          "'scale', 'tol']")
    tol = table.get("tol", DEFAULT.tol)
    norm = table.get("norm", DEFAULT.norm)
    norm = "2" if norm == 2 and not isinstance(norm, bool) else norm  # norm = 2 in TOML
    if isinstance(tol, bool) or not isinstance(tol, (int, float)):
        raise ConfigError(f"{where} tol must be a number > 0; got {tol!r}")
    try:
        return Settle(float(tol), norm,
                      table.get("scale", DEFAULT.scale), table.get("hold", DEFAULT.hold))
    except ConfigError as exc:  # its text already starts with "settle ..."
        text = str(exc)
        raise ConfigError(text if text.startswith(where) else f"{where}: {text}") from None
