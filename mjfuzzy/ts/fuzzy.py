"""The Takagi-Sugeno fuzzy model: rule weights, normalized weights and the global model.

Paper eqs. (2)-(5). A rule base names its premise variables (indices into the state),
the fuzzy sets of each premise, and its rules, each picking one set per premise. Rules
come either as the full grid of all set combinations or as an explicit list.
Everything broadcasts over leading batch dimensions of the state.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError, check_array
from .membership import MembershipFunction

__all__ = ["FuzzySet", "RuleBase", "rule_weights", "normalized_weights", "ts_model_step"]

#: Sum of weights below which the normalized weights fall back to uniform (eq. 5 guard).
WEIGHT_FLOOR = 1e-300


@dataclass(frozen=True)
class FuzzySet:
    """A fuzzy set on one premise variable.

    Parameters
    ----------
    name : str
        Label, e.g. ``"about 0"``.
    mf : MembershipFunction
        Membership function.
    center : float
        Premise value taken as the set's operating point (for the local model, eq. 6).
    """

    name: str
    mf: MembershipFunction
    center: float


@dataclass(frozen=True)
class RuleBase:
    """Premises, their fuzzy sets and the rules of a T-S model.

    Parameters
    ----------
    n_states : int
        State dimension n.
    premises : tuple of int
        State indices of the premise variables z_1..z_p.
    sets : tuple of tuple of FuzzySet
        ``sets[j]`` are the fuzzy sets defined on premise ``j``.
    rules : tuple of tuple of int
        ``rules[i][j]`` is the index (into ``sets[j]``) of the set M_ij of rule i.
    """

    n_states: int
    premises: tuple[int, ...]
    sets: tuple[tuple[FuzzySet, ...], ...]
    rules: tuple[tuple[int, ...], ...]

    def __post_init__(self):
        if len(self.premises) == 0:
            raise ConfigError("a rule base needs at least one premise variable")
        if len(self.sets) != len(self.premises):
            raise ConfigError(f"need one list of fuzzy sets per premise: {len(self.premises)} "
                              f"premises, {len(self.sets)} lists")
        for p in self.premises:
            if not 0 <= p < self.n_states:
                raise ConfigError(f"premise index {p} is outside the state "
                                  f"(0..{self.n_states - 1})")
        if len(self.rules) == 0:
            raise ConfigError("a rule base needs at least one rule")
        for rule in self.rules:
            if len(rule) != len(self.premises):
                raise ConfigError(f"rule {rule} must pick one set per premise "
                                  f"({len(self.premises)})")
            for j, s in enumerate(rule):
                if not 0 <= s < len(self.sets[j]):
                    raise ConfigError(f"rule {rule} picks set {s} of premise {j}, which has "
                                      f"{len(self.sets[j])} sets")
        object.__setattr__(self, "_index", np.asarray(self.rules, dtype=int))

    @classmethod
    def grid(cls, n_states: int, premises, sets) -> RuleBase:
        """All combinations of one set per premise (r = prod of set counts)."""
        rules = tuple(itertools.product(*[range(len(s)) for s in sets]))
        return cls(n_states, tuple(premises), tuple(tuple(s) for s in sets), rules)

    @property
    def n_rules(self) -> int:
        """Number of rules r."""
        return len(self.rules)

    def labels(self) -> list[str]:
        """Readable rule labels, e.g. ``"x1 is about 0 and x2 is about 0"``."""
        out = []
        for rule in self.rules:
            out.append(" and ".join(f"x{self.premises[j] + 1} is {self.sets[j][s].name}"
                                    for j, s in enumerate(rule)))
        return out

    def operating_points(self) -> np.ndarray:
        """State operating point of every rule, shape (r, n).

        Premise variables sit at their sets' centers; the other states are 0.
        """
        x = np.zeros((self.n_rules, self.n_states))
        for i, rule in enumerate(self.rules):
            for j, s in enumerate(rule):
                x[i, self.premises[j]] = self.sets[j][s].center
        return x

    def weights(self, x) -> np.ndarray:
        """Rule weights w_i (eq. 5, product t-norm); see :func:`rule_weights`."""
        return rule_weights(self, x)

    def alpha(self, x):
        """Normalized weights and the vanished-weight flag; see :func:`normalized_weights`."""
        return normalized_weights(self.weights(x))

    def describe(self) -> dict:
        """JSON-ready description."""
        return {
            "premises": [f"x{p + 1}" for p in self.premises],
            "sets": [[{"name": s.name, "center": s.center, "mf": s.mf.describe()} for s in ss]
                     for ss in self.sets],
            "rules": self.labels(),
        }


def _degrees(sets, z) -> list:
    """Each set's membership degree of ``z``; a complement of another set of the same
    premise reuses that set's degree (``1 - mu``) instead of evaluating it again."""
    done = {}
    out = []
    for s in sets:
        mf = s.mf
        of = getattr(mf, "of", None)
        if of is not None and id(of) in done:
            v = 1.0 - done[id(of)]
        else:
            v = mf(z)
        done[id(mf)] = v
        out.append(v)
    return out


def rule_weights(rules: RuleBase, x) -> np.ndarray:
    """Rule weights ``w_i(z) = prod_j mu_ij(z_j)`` (eq. 5, product t-norm).

    Parameters
    ----------
    rules : RuleBase
    x : array_like, shape (..., n)
        State; the premise variables are read from it.

    Returns
    -------
    numpy.ndarray, shape (..., r)
    """
    x = np.asarray(x, dtype=float)
    if x.shape[-1:] != (rules.n_states,):
        check_array("x", x, (rules.n_states,))
    idx = rules._index
    w = None
    for j, p in enumerate(rules.premises):
        z = x[..., p]
        vals = _degrees(rules.sets[j], z)
        # one episode: np.array on scalars is 4x cheaper than np.stack (per-step hot path)
        mu = np.array(vals) if z.ndim == 0 else np.stack(vals, axis=-1)
        wj = mu[..., idx[:, j]]
        w = wj if w is None else w * wj
    return w


def normalized_weights(w):
    """Normalized weights ``alpha_i = w_i / sum_i w_i`` (eq. 5).

    When every weight vanishes (sum below :data:`WEIGHT_FLOOR`, e.g. far outside all
    compact sets) alpha falls back to the uniform ``1/r`` and the flag is set, instead
    of dividing by zero.

    Parameters
    ----------
    w : array_like, shape (..., r)

    Returns
    -------
    alpha : numpy.ndarray, shape (..., r)
        Sums to 1 along the last axis.
    vanished : numpy.ndarray of bool, shape (...)
        True where the fallback was used.
    """
    w = np.asarray(w, dtype=float)
    s = w.sum(axis=-1, keepdims=True)
    vanished = s[..., 0] <= WEIGHT_FLOOR
    if vanished.any():
        safe = np.where(s > WEIGHT_FLOOR, s, 1.0)
        alpha = np.where(s > WEIGHT_FLOOR, w / safe, 1.0 / w.shape[-1])
    else:
        alpha = w / s
    return alpha, vanished


def ts_model_step(alpha, A, B, x, u) -> np.ndarray:
    """Global T-S model ``x(k+1) = sum_i alpha_i (A_i x + B_i u)`` (eq. 3).

    Parameters
    ----------
    alpha : array_like, shape (..., r)
    A : array_like, shape (..., r, n, n)
    B : array_like, shape (..., r, n, m)
    x : array_like, shape (..., n)
    u : array_like, shape (..., m)

    Returns
    -------
    numpy.ndarray, shape (..., n)
    """
    alpha, x, u = np.asarray(alpha), np.asarray(x), np.asarray(u)
    if alpha.ndim == 1 and np.ndim(A) == 3:  # one episode: plain matrix-vector products
        return alpha @ (A @ x + B @ u)
    Ax = np.matmul(A, x[..., None, :, None])[..., 0]  # (..., r, n)
    Bu = np.matmul(B, u[..., None, :, None])[..., 0]
    return np.sum(alpha[..., None] * (Ax + Bu), axis=-2)
