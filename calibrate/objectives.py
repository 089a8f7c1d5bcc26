"""Objectives and constraints computed from fitted surrogates, for any number of responses.

An objective is named after its response and is one of

- ``target``: the relative error to a physical measurement, |y - t| / |t| * 100 (%), as the
  calibration studies minimise it (SPEC, Study B: RERA, REAA);
- ``minimize`` / ``maximize``: the response as it is, in its own units (a study may fit the
  relative error itself as a response and minimise that).

A constraint bounds a predicted response, ``angle <= 30`` or ``force >= 60`` (response units).

:class:`SurrogateObjectives` evaluates all of them for a whole population at once from one
fitted scikit-learn estimator (:class:`surrogates.quadratic.ResponseSurface` or
:class:`surrogates.gp.GaussianProcessSurrogate`) whose outputs are the responses, in order.
"""
from __future__ import annotations

import inspect
import math
import re
from dataclasses import dataclass

import numpy as np
import pandas as pd

from calibrate.errors import UserError

SENSES = ("target", "minimize", "maximize")
SURROGATES = ("quadratic", "gp")


def relative_error(y, target: float) -> np.ndarray:
    """|y - target| / |target| * 100, in % (``y`` and ``target`` in the response's units)."""
    return np.abs(np.asarray(y, dtype=float) - target) / abs(target) * 100.0


@dataclass(frozen=True)
class Objective:
    """One objective of one response.

    response : name of the response (the objective is named after it).
    sense : "target" (relative error to ``target``, %), "minimize" or "maximize" (the
        response itself, its units).
    target : the physical measurement, response units; only for ``sense="target"``; nonzero.
    """

    response: str
    sense: str = "target"
    target: float | None = None

    def __post_init__(self):
        if self.sense not in SENSES:
            raise ValueError(f"objective of {self.response!r}: sense {self.sense!r}; choose "
                             f"{', '.join(SENSES)}")
        if self.sense == "target":
            if self.target is None or not math.isfinite(self.target):
                raise ValueError(f"objective of {self.response!r}: a target needs a finite value")
            if self.target == 0:
                raise ValueError(f"objective of {self.response!r}: target 0 has no relative "
                                 "error; minimise the response (or its square) instead")
        elif self.target is not None:
            raise ValueError(f"objective of {self.response!r}: a target value only goes with "
                             "sense='target'")

    @property
    def name(self) -> str:
        return self.response

    @property
    def column(self) -> str:
        """Column name of the objective in result tables: ``objective:<response>``."""
        return f"objective:{self.response}"

    @property
    def unit(self) -> str:
        return "%" if self.sense == "target" else "response units"

    def value(self, y) -> np.ndarray:
        """The objective as reported: relative error (%) for a target, else ``y`` itself."""
        y = np.asarray(y, dtype=float)
        return relative_error(y, self.target) if self.sense == "target" else y

    def minimised(self, y) -> np.ndarray:
        """The quantity the optimizer minimises: the value, negated for ``maximize``."""
        v = self.value(y)
        return -v if self.sense == "maximize" else v

    def distance(self, y) -> np.ndarray:
        """How far ``y`` is from the ideal in the response's units (|y - t| for a target,
        ``y`` for minimize, ``-y`` for maximize): tolerances are stated in these units."""
        y = np.asarray(y, dtype=float)
        if self.sense == "target":
            return np.abs(y - self.target)
        return y if self.sense == "minimize" else -y

    def describe(self) -> str:
        if self.sense == "target":
            return f"{self.response}: relative error to {self.target:g} (%)"
        return f"{self.response}: {self.sense}d as it is"


def target(response: str, value: float) -> Objective:
    """Relative error of ``response`` to the measured ``value`` (response units), %."""
    return Objective(response, "target", float(value))


def minimize(response: str) -> Objective:
    return Objective(response, "minimize")


def maximize(response: str) -> Objective:
    return Objective(response, "maximize")


_CONSTRAINT = re.compile(r"^\s*([^<>=\s]+)\s*(<=|>=)\s*(\S+)\s*$")


@dataclass(frozen=True)
class Constraint:
    """``response <= bound`` or ``response >= bound`` on the predicted response (its units)."""

    response: str
    op: str
    bound: float

    def __post_init__(self):
        if self.op not in ("<=", ">="):
            raise ValueError(f"constraint on {self.response!r}: op {self.op!r}; use <= or >=")
        if not math.isfinite(self.bound):
            raise ValueError(f"constraint on {self.response!r}: the bound must be finite")

    def violation(self, y) -> np.ndarray:
        """pymoo's convention: <= 0 where the constraint holds, response units."""
        y = np.asarray(y, dtype=float)
        return y - self.bound if self.op == "<=" else self.bound - y

    @classmethod
    def parse(cls, text: str) -> "Constraint":
        """``"angle<=30"`` -> Constraint("angle", "<=", 30.0)."""
        m = _CONSTRAINT.match(text)
        if not m:
            raise ValueError(f"constraint {text!r}: expected NAME<=VALUE or NAME>=VALUE")
        try:
            bound = float(m.group(3))
        except ValueError:
            raise ValueError(f"constraint {text!r}: {m.group(3)!r} is not a number") from None
        return cls(m.group(1), m.group(2), bound)

    def __str__(self) -> str:
        return f"{self.response} {self.op} {self.bound:g}"


def _predict_has_std(model) -> bool:
    try:
        return "return_std" in inspect.signature(model.predict).parameters
    except (TypeError, ValueError):
        return False


class SurrogateObjectives:
    """Vectorised objectives and constraints of a fitted multi-output surrogate.

    model : a fitted estimator whose ``predict(X)`` maps actual-unit factors ``X``
        (n, len(factors)) to the responses (n, len(responses)) in ``responses`` order; a
        ``predict(X, return_std=True)`` (Gaussian process) also gives the predictive sd.
    factors : the model's factor names, in its column order.
    responses : the model's output names, in order.
    objectives, constraints : on responses among ``responses``.
    """

    def __init__(self, model, factors: list[str], responses: list[str],
                 objectives: list[Objective], constraints: list[Constraint] = ()):
        self.model = model
        self.factors = list(factors)
        self.responses = list(responses)
        self.objectives = list(objectives)
        self.constraints = list(constraints)
        if not self.objectives:
            raise ValueError("no objective: give at least one target, minimize or maximize")
        seen = set()
        for o in self.objectives:
            if o.response not in self.responses:
                raise ValueError(f"objective {o.response!r} is not a response of the model "
                                 f"({', '.join(self.responses)})")
            if o.response in seen:
                raise ValueError(f"response {o.response!r} has two objectives; give one")
            seen.add(o.response)
        for c in self.constraints:
            if c.response not in self.responses:
                raise ValueError(f"constraint {c} is on {c.response!r}, not a response of the "
                                 f"model ({', '.join(self.responses)})")
        self._obj_idx = [self.responses.index(o.response) for o in self.objectives]
        self._con_idx = [self.responses.index(c.response) for c in self.constraints]
        self.has_std = _predict_has_std(model)
        # sklearn warns when names are missing on a model fitted with them: hand a frame back
        self._named = getattr(model, "feature_names_in_", None) is not None

    def _x(self, X):
        X = np.atleast_2d(np.asarray(X, dtype=float))
        return pd.DataFrame(X, columns=self.factors) if self._named else X

    def predict(self, X) -> np.ndarray:
        """Predicted responses (n, n_responses), response units."""
        y = np.asarray(self.model.predict(self._x(X)), dtype=float)
        return y.reshape(len(y), -1)

    def predict_std(self, X) -> np.ndarray | None:
        """Predictive standard deviation (n, n_responses), response units; None without one."""
        if not self.has_std:
            return None
        _, sd = self.model.predict(self._x(X), return_std=True)
        sd = np.asarray(sd, dtype=float)
        return sd.reshape(len(sd), -1)

    def values(self, Y) -> np.ndarray:
        """Objective values as reported (n, n_objectives) from predicted responses ``Y``."""
        Y = np.atleast_2d(Y)
        return np.column_stack([o.value(Y[:, j]) for o, j in zip(self.objectives, self._obj_idx)])

    def minimised(self, Y) -> np.ndarray:
        """What the optimizer minimises (n, n_objectives): values, maximised ones negated."""
        Y = np.atleast_2d(Y)
        return np.column_stack([o.minimised(Y[:, j])
                                for o, j in zip(self.objectives, self._obj_idx)])

    def distances(self, Y) -> np.ndarray:
        """:meth:`Objective.distance` of each objective (n, n_objectives), response units."""
        Y = np.atleast_2d(Y)
        return np.column_stack([o.distance(Y[:, j])
                                for o, j in zip(self.objectives, self._obj_idx)])

    def violations(self, Y) -> np.ndarray:
        """Constraint values (n, n_constraints), <= 0 where they hold, response units."""
        Y = np.atleast_2d(Y)
        if not self.constraints:
            return np.zeros((len(Y), 0))
        return np.column_stack([c.violation(Y[:, j])
                                for c, j in zip(self.constraints, self._con_idx)])


def fit_surrogate(data: pd.DataFrame, factors: list[str], responses: list[str],
                  surrogate: str = "quadratic", model: str = "quadratic", seed: int = 0,
                  where: str = ""):
    """Fit one multi-output surrogate of ``responses`` on the runs in ``data``.

    ``surrogate="quadratic"``: :class:`ResponseSurface` in coded units (coding inferred from
    the runs as ``calibrate analyze`` does, with its design checks; ``model`` is
    quadratic, reduced, 2fi or linear).  ``surrogate="gp"``: :class:`GaussianProcessSurrogate`
    with seed ``seed`` (``model`` unused).  Problems are :class:`UserError`; ``where``
    prefixes their messages.
    """
    if surrogate == "quadratic":
        from calibrate.analysis import analyze_table
        _, rsm = analyze_table(data, factors, responses, model=model, where=where)
        return rsm
    if surrogate == "gp":
        from surrogates.gp import GaussianProcessSurrogate
        for name in factors:
            col = data[name].to_numpy(dtype=float)
            if np.ptp(col) == 0:
                raise UserError(f"{where}column '{name}' is constant ({col[0]:g} in every run): "
                                "it cannot be a factor; drop it from --factors")
        return GaussianProcessSurrogate(random_state=seed).fit(
            data[factors], data[responses].to_numpy(dtype=float))
    raise UserError(f"--surrogate {surrogate}: choose {' or '.join(SURROGATES)}")
