r"""Torque profiles as files: the JSON format an optimised (or any) torque profile is saved in and replayed from.

One format for every producer (``el-tensegrity optimize``, :func:`el_tensegrity.ocp.best_jump`) and every
consumer (``el-tensegrity simulate --torque-profile``, ``el-tensegrity jump --torque-profile``, another
simulator): :func:`save_profile` / :func:`load_profile` and the :class:`TorqueProfile` they exchange.

File layout (JSON object, format version 1; SI units; ``*`` = required)::

    {
      "format": "el_tensegrity.torque_profile",        *  identifies the file
      "version": 1,                                    *
      "t_s": [t_0, t_1, ...],                          *  knot times (s), non-decreasing from the start of
                                                          the run; a time given twice is a jump (the release)
      "torque_Nm": [[u_0, u_1, ...], ...],             *  one list per motor, in the model's motor order,
                                                          each as long as t_s; positive closes the joint
      "motors": ["leg 1-7", ...],                         labels of the motors (report leg numbers)
      "interpolation": "linear",                          linear between knots; the first value holds before
                                                          t_0 and the last after the final knot
      "t_release_s": 1.2,                                 the release (end of the wind-up), s; optional
      "start": {"state": "rest" | "compressed",           the state the profile starts from: the form-found
                "face": [0, 2, 5],                        rest state on this open face (0-based end nodes),
                "torque_Nm": 50.0,                        or the static compressed state with this torque
                "x0": [...]},                             held on its jumping pair; optional state [q; v]
      "model": {"fidelity": "jointed", "ground": true, "member_contact": true},
      "params": {...},                                    every Params field (a Params file's keys)
      "metrics": {"predicted": {...}, "resimulated": {...}},
      "meta": {...}                                       producer, solver statistics, ...
    }

Torques are piecewise linear in time between the knots, exactly as :class:`~.actuation.PiecewiseLinear`
(what :func:`el_tensegrity.sim.simulate` replays): :meth:`TorqueProfile.table`.  Files are written
atomically (:mod:`el_tensegrity.io`); a malformed file raises :class:`ProfileError` naming the key.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..io import jsonable, write_json_atomic
from .actuation import PiecewiseLinear

__all__ = ["TorqueProfile", "ProfileError", "save_profile", "load_profile", "motor_labels", "PROFILE_FORMAT",
           "PROFILE_VERSION", "START_STATES"]

PROFILE_FORMAT = "el_tensegrity.torque_profile"
PROFILE_VERSION = 1
#: What a profile starts from: the form-found rest state, or the static compressed state (torque held).
START_STATES = ("rest", "compressed")


class ProfileError(ValueError):
    """A torque-profile file or object is malformed; ``key`` names the offending entry."""

    def __init__(self, message: str, key: str | None = None):
        super().__init__(message)
        self.key = key


@dataclass
class TorqueProfile:
    """A torque profile with what is needed to replay it.

    ``t_s`` (K,) knot times (s, non-decreasing; a repeated time is a jump); ``torque_Nm`` (K × n_motors,
    N·m, positive closes the joint); ``start`` — ``{"state": "rest" | "compressed", "face": [...],
    "torque_Nm": τ_hold, "x0": optional state}``; ``params`` — the robot's Params fields (dict) or None;
    ``model`` — how the model was built; ``metrics`` — ``{"predicted": ..., "resimulated": ...}``.
    """

    t_s: np.ndarray
    torque_Nm: np.ndarray
    motors: list = field(default_factory=list)
    start: dict = field(default_factory=lambda: {"state": "rest"})
    params: dict | None = None
    model: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    t_release_s: float | None = None

    def __post_init__(self):
        t = np.asarray(self.t_s, float).ravel()
        U = np.asarray(self.torque_Nm, float)
        if U.ndim == 1:
            U = U[:, None]
        if t.size < 1:
            raise ProfileError("t_s must hold at least one knot time", "t_s")
        if U.shape[0] != t.size:
            raise ProfileError(f"torque_Nm has {U.shape[0]} rows for {t.size} knot times (t_s): one value per "
                               f"knot and motor is needed", "torque_Nm")
        if not np.all(np.isfinite(t)):
            raise ProfileError("t_s must be finite numbers (s)", "t_s")
        if not np.all(np.isfinite(U)):
            raise ProfileError("torque_Nm must be finite numbers (N·m)", "torque_Nm")
        if np.any(np.diff(t) < 0):
            raise ProfileError(f"t_s must be non-decreasing (a repeated time is a jump), got {t.tolist()}", "t_s")
        d = np.diff(t) == 0
        if np.any(d[1:] & d[:-1]):
            raise ProfileError("t_s: at most two knots may share a time (one jump)", "t_s")
        self.t_s, self.torque_Nm = t, U
        if self.motors and len(self.motors) != U.shape[1]:
            raise ProfileError(f"motors lists {len(self.motors)} labels for {U.shape[1]} torque columns", "motors")
        if self.t_release_s is not None:
            tr = self.t_release_s
            if isinstance(tr, bool) or not isinstance(tr, (int, float)) or not t[0] <= tr <= t[-1]:
                raise ProfileError(f"t_release_s = {tr!r} is not allowed: a time in [{t[0]:g}, {t[-1]:g}] s",
                                   "t_release_s")
            self.t_release_s = float(tr)
        if not isinstance(self.start, dict) or self.start.get("state") not in START_STATES:
            raise ProfileError(f"start = {self.start!r} is not allowed: a dict with 'state' one of {START_STATES}",
                               "start")

    # ------------------------------------------------------------------ views
    @property
    def n_motors(self) -> int:
        return int(self.torque_Nm.shape[1])

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])

    def table(self) -> PiecewiseLinear:
        """The profile as the :class:`~.actuation.PiecewiseLinear` that ``simulate`` replays."""
        return PiecewiseLinear(self.t_s.copy(), self.torque_Nm.copy())

    def check_motors(self, n_motors: int) -> None:
        """Refuse a profile whose motor count does not match a model's ``nu``."""
        if self.n_motors != n_motors:
            raise ProfileError(f"the profile has {self.n_motors} torque columns but the model has {n_motors} "
                               f"motors", "torque_Nm")

    # ------------------------------------------------------------------ (de)serialisation
    def to_dict(self) -> dict:
        return jsonable({
            "format": PROFILE_FORMAT, "version": PROFILE_VERSION, "t_s": self.t_s,
            "torque_Nm": self.torque_Nm.T, "motors": list(self.motors), "interpolation": "linear",
            **({} if self.t_release_s is None else {"t_release_s": self.t_release_s}),
            "start": self.start, "model": self.model, "params": self.params, "metrics": self.metrics,
            "meta": self.meta,
        })

    @classmethod
    def from_dict(cls, d: Any, source: str = "<profile>") -> "TorqueProfile":
        if not isinstance(d, dict):
            raise ProfileError(f"{source}: a torque profile is a JSON object, got {type(d).__name__}")
        if d.get("format") != PROFILE_FORMAT:
            raise ProfileError(f"{source}: format = {d.get('format')!r} is not allowed: must be {PROFILE_FORMAT!r}",
                               "format")
        if d.get("version") != PROFILE_VERSION:
            raise ProfileError(f"{source}: version = {d.get('version')!r} is not supported (this reader: "
                               f"{PROFILE_VERSION})", "version")
        if d.get("interpolation", "linear") != "linear":
            raise ProfileError(f"{source}: interpolation = {d.get('interpolation')!r} is not allowed: 'linear'",
                               "interpolation")
        for key in ("t_s", "torque_Nm"):
            if key not in d:
                raise ProfileError(f"{source}: the key {key!r} is missing", key)
        try:
            t = np.asarray(d["t_s"], float)
        except (TypeError, ValueError):
            raise ProfileError(f"{source}: t_s must be a list of numbers (s)", "t_s") from None
        cols = d["torque_Nm"]
        if not isinstance(cols, list) or not cols or not all(isinstance(c, list) for c in cols):
            raise ProfileError(f"{source}: torque_Nm must be a list of lists, one per motor", "torque_Nm")
        if any(len(c) != t.size for c in cols):
            raise ProfileError(f"{source}: every torque_Nm list must have len(t_s) = {t.size} values", "torque_Nm")
        try:
            U = np.asarray(cols, float).T
        except (TypeError, ValueError):
            raise ProfileError(f"{source}: torque_Nm must hold numbers (N·m; null is not allowed)",
                               "torque_Nm") from None
        try:
            return cls(t, U, list(d.get("motors") or []), dict(d.get("start") or {"state": "rest"}),
                       d.get("params"), dict(d.get("model") or {}), dict(d.get("metrics") or {}),
                       dict(d.get("meta") or {}), d.get("t_release_s"))
        except ProfileError as exc:
            raise ProfileError(f"{source}: {exc}", exc.key) from None


def save_profile(path, profile: TorqueProfile) -> None:
    """Write ``profile`` to ``path`` as JSON, atomically."""
    if not isinstance(profile, TorqueProfile):
        raise TypeError(f"save_profile expects a TorqueProfile, got {type(profile).__name__}")
    write_json_atomic(path, profile.to_dict())


def load_profile(path) -> TorqueProfile:
    """Read a torque-profile JSON file (see the module docstring); :class:`ProfileError` on a malformed file,
    ``OSError`` if it cannot be read."""
    src = os.fspath(path)
    with open(path, "rb") as fh:
        raw = fh.read()
    try:
        data = json.loads(raw.decode("utf-8"), parse_constant=_reject_constant)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ProfileError(f"{src}: not a JSON torque profile ({exc})") from None
    return TorqueProfile.from_dict(data, src)


def _reject_constant(name):
    raise ProfileError(f"{name} is not allowed in a torque profile: values must be finite")


def motor_labels(topology) -> list[str]:
    """``["leg 1-7", ...]``: the report's 1-based end-node numbers of every leg, in motor order."""
    return [f"leg {i + 1}-{j + 1}" for i, j in topology.legs]

