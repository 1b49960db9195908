"""Angle wrapping: one definition for the whole package.

:func:`wrap_angle` maps angles to [-pi, pi) as ``mod(a + pi, 2 pi) - pi`` for
NumPy arrays and torch tensors (``torch.remainder``, so policies' Jacobians
go through autograd); the baselines, metrics, tasks and observations all call
it.  (The plant's integrator chart, :meth:`ferl_ctrl.Plant.wrap`, keeps its own
floor-based form, bit for bit what the shipped results were computed with.)
"""

import numpy as np

from .checks import _show
from .exceptions import FerlArgument

__all__ = ["wrap_angle"]

TWO_PI = 2.0 * np.pi


def wrap_angle(a):
    """Angles mapped to [-pi, pi).

    Parameters
    ----------
    a : float, array_like or torch.Tensor
        Angles in radians.

    Returns
    -------
    ndarray or torch.Tensor
        Same shape; a tensor for a tensor.

    Examples
    --------
    >>> float(wrap_angle(3 * np.pi / 2)), float(wrap_angle(np.pi))
    (-1.5707963267948966, -3.141592653589793)
    """
    if type(a).__module__.startswith("torch"):
        import torch

        return torch.remainder(a + np.pi, TWO_PI) - np.pi
    arr = np.asarray(a)
    if arr.dtype.kind not in "iuf":
        raise FerlArgument(f"angles must be real numbers (rad), got {_show(a)}")
    return np.mod(arr + np.pi, TWO_PI) - np.pi
