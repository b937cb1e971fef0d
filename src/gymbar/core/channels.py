"""Input channels: prescribed joint angles, joint torques, activations, the shoulder's rest-point
shift, as one piecewise polynomial of time (scipy ``PPoly`` layout), the form the compiled
integrator evaluates (value, first and second derivative).  Time in s; each channel in its own
unit (rad, N m, dimensionless, m).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PPoly, make_interp_spline


@dataclass
class Channels:
    """Input channels as one piecewise polynomial: breaks ``x`` (s), coefficients ``c[k+1, m, nch]``."""

    names: tuple
    x: np.ndarray
    c: np.ndarray

    @classmethod
    def empty(cls) -> "Channels":
        return cls((), np.array([0.0, 1.0]), np.zeros((1, 1, 1)))

    @classmethod
    def from_samples(cls, names, t, values, k: int = 5) -> "Channels":
        """Interpolating spline of degree ``k`` (default quintic, so the second derivative is smooth)
        through samples ``values[len(t), len(names)]``."""
        t = np.asarray(t, dtype=float)
        values = np.asarray(values, dtype=float).reshape(len(t), len(names))
        pps = [PPoly.from_spline(make_interp_spline(t, values[:, j], k=k)) for j in range(len(names))]
        return cls.from_ppolys(names, pps)

    @classmethod
    def from_ppolys(cls, names, pps) -> "Channels":
        """Stack scipy PPoly objects (one per channel) that share their breakpoints."""
        x = pps[0].x
        if any(pp.x is not x and (pp.x.shape != x.shape or np.any(pp.x != x)) for pp in pps):
            raise ValueError("channels must share their breakpoints")
        c = np.stack([pp.c for pp in pps], axis=2)
        # from_spline pads repeated end knots with zero-length pieces; drop them
        keep = np.diff(x) > 0
        x = np.concatenate([x[:-1][keep], x[-1:]])
        return cls(tuple(names), np.ascontiguousarray(x), np.ascontiguousarray(c[:, keep, :]))

    @classmethod
    def from_functions(cls, names, funcs, t0: float, t1: float, rate: float = 1000.0) -> "Channels":
        """Sample python functions of time on ``[t0, t1]`` at ``rate`` Hz and interpolate them."""
        t = np.linspace(t0, t1, max(int(round((t1 - t0) * rate)) + 1, 8))
        return cls.from_samples(names, t, np.column_stack([np.broadcast_to(f(t), t.shape) for f in funcs]))

    @classmethod
    def constant(cls, names, values, t0: float = -1e3, t1: float = 1e3) -> "Channels":
        c = np.zeros((1, 1, len(names)))
        c[0, 0, :] = values
        return cls(tuple(names), np.array([t0, t1]), c)

    def select(self, order) -> "Channels":
        """Channels re-ordered (or subset) to ``order``; missing names are an error."""
        missing = [n for n in order if n not in self.names]
        if missing:
            raise KeyError(f"input channel(s) {missing} not given; have {self.names}")
        idx = [self.names.index(n) for n in order]
        if not idx:
            return Channels.empty()
        return Channels(tuple(order), self.x, np.ascontiguousarray(self.c[:, :, idx]))

    def __call__(self, t, nu: int = 0) -> np.ndarray:
        return PPoly(self.c, self.x)(t, nu)
