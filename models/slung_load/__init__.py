"""The quadrotor with a slung load, in one place.

* :mod:`~ferl_ctrl.models.slung_load.dynamics`: the exact model (force inputs
  and wind, :func:`plant`) and its checks (energy, momentum, load position);
* :mod:`~ferl_ctrl.models.slung_load.tracking`: the paper's velocity-commanded
  tracking task (:func:`tracking_plant` with reference and clock,
  :func:`tracking_task`, the gust wind);
* :mod:`~ferl_ctrl.models.slung_load.tracker`: the model-based baseline, an
  LQR tracker with integral action (:class:`~ferl_ctrl.SlungLoadTracker`,
  :func:`~ferl_ctrl.create_slung_load_tracker_iosystem`).

Every public name of the three is importable from here.

Examples
--------
>>> from ferl_ctrl.models import slung_load
>>> slung_load.plant().param_names, slung_load.tracking_plant().n_states
(('m_q', 'm_l', 'L'), 17)
"""

from .dynamics import (
    ALPHA_MAX,
    CABLE_LENGTHS,
    DT,
    F_MAX,
    INPUT_NAMES,
    L_NOMINAL,
    M_L,
    M_Q,
    NOMINAL,
    PARAM_NAMES,
    STATE_NAMES,
    THRUST_TO_WEIGHT,
    G,
    angles_from_load,
    default_space,
    energy,
    hover_force,
    hover_input,
    load_position,
    momentum,
    plant,
)
from .tracker import SlungLoadTracker, circle_reference, create_slung_load_tracker_iosystem
from .tracking import (
    ERROR_SCALE,
    K_SWING,
    K_V,
    OBS_CLIP,
    REFERENCE_PERIOD,
    TRACK_DT,
    TRACK_INPUT_NAMES,
    TRACK_STATE_NAMES,
    TRACKING_OBSERVATION,
    V_MAX,
    gust_wind,
    reference,
    tracking_plant,
    tracking_task,
    tracking_x0,
    wind_force,
)

__all__ = [
    "G", "M_Q", "M_L", "L_NOMINAL", "CABLE_LENGTHS", "NOMINAL", "THRUST_TO_WEIGHT", "F_MAX",
    "DT", "ALPHA_MAX", "STATE_NAMES", "INPUT_NAMES", "PARAM_NAMES", "default_space", "plant",
    "hover_force", "hover_input", "load_position", "angles_from_load", "energy", "momentum",
    "TRACK_DT", "V_MAX", "K_V", "K_SWING", "REFERENCE_PERIOD", "TRACK_STATE_NAMES",
    "TRACK_INPUT_NAMES", "TRACKING_OBSERVATION", "OBS_CLIP", "ERROR_SCALE", "reference",
    "gust_wind", "wind_force", "tracking_plant", "tracking_x0", "tracking_task",
    "SlungLoadTracker", "circle_reference", "create_slung_load_tracker_iosystem",
]
