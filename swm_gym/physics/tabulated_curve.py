"""The compiled kernels' tabulated torque curve, evaluated in numpy.

The kernels (swm_gym.physics.dynamics_nb, the env's task step, the compiled controllers of
swm_gym.control.context_nb and its siblings) read g(c) from the cubic-spline table of
:func:`swm_gym.physics.torque_nb.g_table` (2048 cells in s = sqrt(1 - |c|)), which differs from
the closed form :meth:`TorqueCurve.g` by ~1e-9 of the peak. :class:`TabulatedCurve` is a
:class:`TorqueCurve` whose ``g`` is that table, so a numpy reference (the controllers'
``backend="numpy"``, torque.torque_matrix) can run on exactly the curve the compiled code
evaluates: ``dataclasses.replace(params, curve=TabulatedCurve.of(params.curve))``.
Tabulating it again (torque_nb.g_table of a TabulatedCurve) gives the same table to rounding:
the spline interpolant of a spline with the same knots and end conditions is that spline.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from swm_gym.physics.torque_curve import TorqueCurve

__all__ = ["TabulatedCurve"]


@dataclass(frozen=True)
class TabulatedCurve(TorqueCurve):
    """A :class:`TorqueCurve` whose ``g`` reads the kernels' spline table (module doc);
    ``f`` and ``peak`` stay the closed form's."""

    @classmethod
    def of(cls, curve: TorqueCurve) -> TabulatedCurve:
        """The tabulated form of ``curve`` (same widths, weights, scale and source)."""
        return cls(curve.widths, curve.weights, curve.scale, curve.source)

    @functools.cached_property
    def table(self) -> np.ndarray:
        """(cells, 4) cubic coefficients (torque_nb.g_table of the closed form)."""
        from swm_gym.physics.torque_nb import g_table

        return g_table(TorqueCurve(self.widths, self.weights, self.scale, self.source))

    def g(self, c: np.ndarray) -> np.ndarray:
        """g(c) from the table, as torque_nb.torque_matrix_one reads it (any shape)."""
        t = self.table
        n = t.shape[0]
        x = np.sqrt(np.maximum(1.0 - np.abs(np.asarray(c, dtype=float)), 0.0)) * n
        i = np.minimum(x.astype(np.int64), n - 1)
        x = x - i
        return t[i, 0] + x * (t[i, 1] + x * (t[i, 2] + x * t[i, 3]))
