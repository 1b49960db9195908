"""Angle wrapping: one definition for the whole package.

:func:`wrap_angle` maps angles to [-pi, pi) as
``a - 2 pi floor((a + pi) / 2 pi)`` for NumPy arrays and torch tensors
(``torch.floor`` has zero gradient, so policies' Jacobians go through autograd
unchanged); an angle already in [-pi, pi) is returned exactly.  The plant's
chart (:meth:`ferl_ctrl.Plant.wrap`, the states :meth:`ferl_ctrl.Plant.step`
and :func:`ferl_ctrl.rollout` return, the angle outputs of ``Plant.to_iosys``),
the baselines, metrics, tasks and observations all call it.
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

        return a - TWO_PI * torch.floor((a + np.pi) / TWO_PI)
    arr = np.asarray(a)
    if arr.dtype.kind not in "iuf":
        raise FerlArgument(f"angles must be real numbers (rad), got {_show(a)}")
    return arr - TWO_PI * np.floor((arr + np.pi) / TWO_PI)
