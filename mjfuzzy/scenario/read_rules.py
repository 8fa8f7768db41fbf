"""A scenario file's rule base: membership functions by name (eqs. 2-3), the premises
(eq. 4), the rules and their operating points and poles."""

from __future__ import annotations

from ..errors import ConfigError, UnknownNameError
from ..ts import membership as mfs
from ..ts.fuzzy import FuzzySet, RuleBase
from ..ts.placement import validate_poles
from .keys import SCENARIO as _SECTIONS
from .toml_values import (
    _check,
    _complex,
    _is_complex,
    _keys,
    _list,
    _matrix,
    _own,
    _str,
    _unique,
    parse_number,
)

__all__ = ["RuleSections", "MEMBERSHIP_TYPES"]


_MEMBERSHIP_CLASSES = {"gaussian": mfs.Gaussian, "sigmoid": mfs.Sigmoid,
                       "sigmoid_band": mfs.SigmoidBand, "triangular": mfs.Triangular,
                       "trapezoidal": mfs.Trapezoidal, "complement": mfs.Complement}

#: ``type`` of a membership function -> (class, its parameters in the order the class
#: takes them: the ``membership.TYPE`` section of :mod:`mjfuzzy.scenario.keys`).
MEMBERSHIP_TYPES = {t: (cls, _SECTIONS[f"membership.{t}"].names)
                    for t, cls in _MEMBERSHIP_CLASSES.items()}


class RuleSections:
    """The rule base's sections of a scenario file: the membership functions by name, the
    premises and the rules' layout (operating points, poles). Mixed into the reader
    (:mod:`mjfuzzy.scenario.reader`)."""

    def _membership(self):
        table = self.raw.get("membership", {})
        _check(table, "membership", "[membership]", free=_own(table))
        out = {}

        def build(name, spec, seen=()):
            if name in out:
                return out[name]
            where = f"membership.{name}"
            if name in seen:
                raise ConfigError(f"{where}: complements refer to each other in a loop")
            _check(spec, "membership.NAME", where,
                   free=tuple(k for _, ks in MEMBERSHIP_TYPES.values() for k in ks))
            kind = spec["type"]
            if not isinstance(kind, str) or kind not in MEMBERSHIP_TYPES:
                raise UnknownNameError(f"{where}: unknown type {kind!r}; known: "
                                       f"{sorted(MEMBERSHIP_TYPES)}")
            cls, params = MEMBERSHIP_TYPES[kind]
            _keys(spec, _SECTIONS["membership.NAME"].names + params, where,
                  required=_SECTIONS[f"membership.{kind}"].required)
            if kind == "complement":
                of = spec["of"]
                if not isinstance(of, str) or of not in table:
                    raise UnknownNameError(f"{where}: complement of unknown function {of!r}; "
                                           f"known: {sorted(table)}")
                out[name] = cls(build(of, table[of], seen + (name,)))
            else:
                out[name] = cls(*(parse_number(spec[k], f"{where}.{k}") for k in params))
            return out[name]
        for name, spec in table.items():
            build(name, spec)
        return out

    def _premises(self):
        functions = self._membership()
        premises, sets = [], []
        for i, p in enumerate(_list(self.raw["premises"], "[[premises]]")):
            where = f"[[premises]] {i + 1}"
            _check(p, "premises", where)
            premises.append(self._state_index(p["state"], f"{where} state"))
            row = []
            for j, s in enumerate(_list(p["sets"], f"{where} sets")):
                w = f"{where} set {j + 1}"
                _check(s, "premises.sets", w)
                mf = s["mf"]
                if isinstance(mf, str):
                    if mf not in functions:
                        raise UnknownNameError(f"{w}: unknown membership function {mf!r}; "
                                               f"[membership] defines {sorted(functions)}")
                    mf = functions[mf]
                else:
                    raise ConfigError(f"{w} mf must name a function of [membership]; got {mf!r}")
                row.append(FuzzySet(_str(s["name"], f"{w} name"), mf,
                                    parse_number(s.get("center", 0.0), f"{w} center")))
            if not row:
                raise ConfigError(f"{where} needs at least one set")
            _unique([s.name for s in row], f"{where} set names")
            sets.append(tuple(row))
        if not premises:
            raise ConfigError("[[premises]] needs at least one premise")
        _unique(premises, "[[premises]] states")
        return tuple(premises), tuple(sets)

    def _layout(self, name, table, premises, sets):
        where = f"layouts.{name}"
        _check(table, "layouts.NAME", where)
        given = table["rules"]
        if given == "grid":
            rules = RuleBase.grid(self.n, premises, sets)
        else:
            picked = []
            for i, rule in enumerate(_list(given, f"{where} rules")):
                rule = [rule] if isinstance(rule, str) else rule
                _list(rule, f"{where} rule {i + 1}", len(premises))
                idx = []
                for j, label in enumerate(rule):
                    labels = [s.name for s in sets[j]]
                    if label not in labels:
                        raise UnknownNameError(f"{where} rule {i + 1}: premise {j + 1} has no "
                                               f"set {label!r}; its sets: {labels}")
                    idx.append(labels.index(label))
                picked.append(tuple(idx))
            _unique(picked, f"{where} rules")
            rules = RuleBase(self.n, premises, sets, tuple(picked))
        r = rules.n_rules
        named = self.raw.get("poles", {})
        _check(named, "poles", "[poles]", free=_own(named))
        chosen = table["poles"]
        if isinstance(chosen, str):
            chosen = [chosen] * r  # one named pole set for every rule
        elif isinstance(chosen, list) and chosen and not any(isinstance(v, list) for v in chosen) \
                and not all(isinstance(v, str) and not _is_complex(v) for v in chosen):
            chosen = [chosen] * r  # one pole set (numbers) for every rule
        _list(chosen, f"{where} poles (one pole set per rule)", r)
        poles = []
        for i, row in enumerate(chosen):
            w = f"{where} poles of rule {i + 1}"
            if isinstance(row, str):
                if row not in named:
                    raise UnknownNameError(f"{w}: unknown pole set {row!r}; [poles] defines "
                                           f"{sorted(named)}")
                w, row = f"poles.{row}", named[row]
            values = tuple(_complex(v, w) for v in _list(row, w))
            validate_poles(values, self.n, self.m)
            poles.append(tuple(v if v.imag else v.real for v in values))
        x_ops = (None if "x_ops" not in table else
                 _matrix(table["x_ops"], f"{where} x_ops", (r, self.n)))
        u_ops = (None if "u_ops" not in table else
                 _matrix(table["u_ops"], f"{where} u_ops", (r, self.m)))
        return rules, tuple(poles), x_ops, u_ops
