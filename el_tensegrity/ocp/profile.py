r"""The torque parameterisation of a whole jump: wind-up of free duration, release, push-off until take-off.

Time line (``t = 0`` at the start state):

* **wind-up** ``[0, T_w]`` — from the form-found rest state the motors compress the jumping pair; ``T_w`` is a
  decision variable in ``[T_w,min, T_w,max]`` (default bound 2 s), so the knot times (fractions of ``T_w``)
  move with it;
* **release** at ``T_w`` — the torque may jump (the first push-off knot is a separate value from the last
  wind-up knot: the cam lets go);
* **push-off** ``[T_w, T_w + T_p]`` — until the robot is in the air (``T_p`` fixed, default 50 ms; the
  problem requires every node off the ground at its end, so the ballistic apex of the final state is the
  apex of the flight).

Each phase is split into *stages* (the unit of multiple shooting): wind-up stages are fractions of ``T_w``
(default 0.6, 0.4), push-off stages fixed durations (default 8 ms, 42 ms).  Inside a stage the torque is
piecewise linear over ``K_s`` equal knot intervals; neighbouring stages share their boundary knot, so a phase
with ``knots`` knots has ``knots − 1`` intervals shared out over its stages, the spare ones to the stages
nearest the release: the knot density is highest where the dynamics are fastest (the first milliseconds of
the push-off, the end of the wind-up).  The *release-phase* problem has no wind-up: it starts from the
static compressed state (torque held) and shapes the push-off only.

Channels: ``symmetric`` — one profile for both motors of the jumping pair; ``independent`` — one each.
The other four motors stay at zero.

Decision vector ``z`` (dimensionless, so every entry is O(1) for the optimiser): ``[T_w/T_w,max]`` (when the
wind-up is free), then per channel the wind-up knots and the push-off knots divided by ``τ_max``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..control.actuation import PiecewiseLinear

__all__ = ["JumpProfile", "Stage", "PHASES"]

PHASES = ("whole", "release")


@dataclass(frozen=True)
class Stage:
    """One stage: ``phase`` (``wind_up`` | ``push_off``), its duration — a fraction of ``T_w`` (wind-up) or
    seconds (push-off) —, ``intervals`` knot intervals and the index of its first knot in its phase."""

    phase: str
    duration: float
    intervals: int
    first_knot: int


def _share(n_intervals: int, n_stages: int, dense_last: bool) -> list[int]:
    base, extra = divmod(n_intervals, n_stages)
    ks = [base] * n_stages
    order = range(n_stages - 1, -1, -1) if dense_last else range(n_stages)
    for i, s in enumerate(order):
        if i < extra:
            ks[s] += 1
    return ks


@dataclass(frozen=True)
class JumpProfile:
    """Shape of the whole-jump torque profile (see the module docstring).

    ``phase``: ``"whole"`` (wind-up + release + push-off) or ``"release"`` (push-off only);
    ``knots``: knots per phase (≥ stages + 1); ``wind_up_fractions``: stage fractions of ``T_w`` (sum 1);
    ``push_off_s``: stage durations of the push-off (s); ``channels``: 1 (symmetric) or 2 (independent).
    """

    phase: str = "whole"
    knots: int = 7
    wind_up_fractions: tuple = (0.6, 0.4)
    push_off_s: tuple = (0.008, 0.042)
    channels: int = 1
    stages: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if self.phase not in PHASES:
            raise ValueError(f"phase = {self.phase!r} is not allowed: choose one of {PHASES}")
        if self.channels not in (1, 2):
            raise ValueError(f"channels = {self.channels!r} is not allowed: 1 (symmetric) or 2 (independent)")
        fr = tuple(float(f) for f in self.wind_up_fractions)
        po = tuple(float(d) for d in self.push_off_s)
        object.__setattr__(self, "wind_up_fractions", fr)
        object.__setattr__(self, "push_off_s", po)
        if not po or any(not (np.isfinite(d) and d > 0) for d in po):
            raise ValueError(f"push_off_s = {po} is not allowed: one or more stage durations > 0 s")
        if self.phase == "whole" and (not fr or any(f <= 0 for f in fr) or abs(sum(fr) - 1) > 1e-12):
            raise ValueError(f"wind_up_fractions = {fr} is not allowed: positive fractions of T_w summing to 1")
        n_st = max(len(fr) if self.phase == "whole" else 0, len(po))
        if isinstance(self.knots, bool) or not isinstance(self.knots, (int, np.integer)) or self.knots < n_st + 1:
            raise ValueError(f"knots = {self.knots!r} is not allowed: an integer >= {n_st + 1} (knots per phase, "
                             f"at least one interval per stage)")
        stages = []
        if self.phase == "whole":
            k0 = 0
            for f, k in zip(fr, _share(self.knots - 1, len(fr), dense_last=True)):
                stages.append(Stage("wind_up", f, k, k0))
                k0 += k
        k0 = 0
        for d, k in zip(po, _share(self.knots - 1, len(po), dense_last=False)):
            stages.append(Stage("push_off", d, k, k0))
            k0 += k
        object.__setattr__(self, "stages", tuple(stages))

    # ------------------------------------------------------------------ layout of z
    @property
    def has_wind_up(self) -> bool:
        return self.phase == "whole"

    @property
    def n_wind_up_knots(self) -> int:
        return self.knots if self.has_wind_up else 0

    @property
    def n_push_off_knots(self) -> int:
        return self.knots

    @property
    def knots_per_channel(self) -> int:
        return self.n_wind_up_knots + self.n_push_off_knots

    @property
    def n_z(self) -> int:
        """Length of the decision vector ``z``."""
        return int(self.has_wind_up) + self.channels * self.knots_per_channel

    @property
    def push_off_duration(self) -> float:
        return float(sum(self.push_off_s))

    def knot_index(self, channel: int, phase: str, k: int) -> int:
        """Index in ``z`` of knot ``k`` of ``phase`` for ``channel``."""
        base = int(self.has_wind_up) + channel * self.knots_per_channel
        return base + (k if phase == "wind_up" else self.n_wind_up_knots + k)

    def names(self) -> list[str]:
        """One label per entry of ``z``."""
        out = ["T_wind_up/T_max"] if self.has_wind_up else []
        for c in range(self.channels):
            out += [f"tau[{c}].wind_up[{k}]/tau_max" for k in range(self.n_wind_up_knots)]
            out += [f"tau[{c}].push_off[{k}]/tau_max" for k in range(self.n_push_off_knots)]
        return out

    def stage_knots(self, stage: Stage, channel: int) -> list[int]:
        """Indices in ``z`` of the knots of ``stage`` for ``channel`` (``intervals + 1`` of them)."""
        return [self.knot_index(channel, stage.phase, stage.first_knot + j) for j in range(stage.intervals + 1)]

    # ------------------------------------------------------------------ times
    def stage_durations(self, T_w):
        """Duration of every stage (s) for a wind-up of ``T_w`` s (numbers or CasADi expressions)."""
        return [s.duration * T_w if s.phase == "wind_up" else s.duration for s in self.stages]

    def wind_up_time(self, z, T_max: float) -> float:
        """``T_w`` (s) of a numeric ``z`` (0 for the release phase)."""
        return float(z[0]) * T_max if self.has_wind_up else 0.0

    def knot_times(self, T_w: float) -> dict:
        """Absolute knot times (s): ``{"wind_up": (n_w,), "push_off": (n_p,)}``; the push-off starts at ``T_w``."""
        out = {"wind_up": np.zeros(0), "push_off": np.zeros(0)}
        for phase, t0 in (("wind_up", 0.0), ("push_off", T_w)):
            ts, t = [t0], t0
            for s, d in zip(self.stages, self.stage_durations(T_w)):
                if s.phase != phase:
                    continue
                ts += list(t + d * np.arange(1, s.intervals + 1) / s.intervals)
                t += d
            if phase == "push_off" or self.has_wind_up:
                out[phase] = np.array(ts)
        return out

    def channel_values(self, z, tau_max: float) -> dict:
        """Knot torques (N·m) per phase: ``{"wind_up": (channels, n_w), "push_off": (channels, n_p)}``."""
        z = np.asarray(z, float).ravel()
        w = np.array([[z[self.knot_index(c, "wind_up", k)] for k in range(self.n_wind_up_knots)]
                      for c in range(self.channels)]).reshape(self.channels, -1) * tau_max
        p = np.array([[z[self.knot_index(c, "push_off", k)] for k in range(self.n_push_off_knots)]
                      for c in range(self.channels)]) * tau_max
        return {"wind_up": w, "push_off": p}

    def table(self, z, T_max: float, tau_max: float, B: np.ndarray) -> PiecewiseLinear:
        """The motor torques (nu columns, N·m) of ``z`` in absolute time, as ``simulate`` replays them; the
        release is a jump at ``T_w`` (two knots at the same time).  ``B`` (nu × channels) maps channels to
        motors."""
        T_w = self.wind_up_time(z, T_max)
        kt, vals = self.knot_times(T_w), self.channel_values(z, tau_max)
        ts = list(kt["wind_up"]) + list(kt["push_off"])
        U = np.concatenate([vals["wind_up"], vals["push_off"]], axis=1).T @ np.asarray(B, float).T
        return PiecewiseLinear(np.array(ts), U)

    def ramp_and_release(self, T_ramp: float, tau: float, T_max: float, tau_max: float,
                         push_off: float = 0.0) -> np.ndarray:
        """``z`` of the ramp-and-release profile: 0 → ``tau`` (N·m) linearly over ``T_ramp`` s, release to
        ``push_off`` N·m (default 0, held through the push-off).  The release phase: the push-off value only."""
        z = np.zeros(self.n_z)
        if self.has_wind_up:
            z[0] = T_ramp / T_max
            frac = self.knot_times(1.0)["wind_up"]  # knot fractions of T_w
            for c in range(self.channels):
                for k, f in enumerate(frac):
                    z[self.knot_index(c, "wind_up", k)] = tau * f / tau_max
        for c in range(self.channels):
            for k in range(self.n_push_off_knots):
                z[self.knot_index(c, "push_off", k)] = push_off / tau_max
        return z
