"""Policies as static maps of the plant state.

A :class:`Policy` maps plant states ``x`` (N, n_x) to actions (N, n_act): it
applies its own observation function first (looked up by name in
:data:`~ferl_ctrl.OBSERVATIONS`, so a saved policy records only the name) and knows its
action bounds.  :class:`~ferl_ctrl.PolicyBank` (:mod:`ferl_ctrl.bank`) evaluates K
policies on N states in one call; the MLP's forward pass is :mod:`ferl_ctrl.mlp`.

.. math::

    \\pi_i(x) = u_{\\max} \\tanh\\big(W_L\\,\\sigma(\\dots\\sigma(W_1\\,o(x) + b_1)
    \\dots) + b_L\\big), \\qquad o(x) = [\\cos\\theta, \\sin\\theta, \\dot\\theta]
"""

import numpy as np
import torch

from ._policy_io import register_kind
from .checks import _show, choice, finite_array, positive_int, real_check
from .exceptions import FerlArgument, FerlDimension, FerlValueError
from .mlp import ACTIVATIONS, mlp_forward
from .observations import (
    OBSERVATIONS,
    _check_observation,
    discretize,
    observe,
    register_observation,
)

__all__ = [
    "OBSERVATIONS",
    "register_observation",
    "observe",
    "discretize",
    "Policy",
    "LinearPolicy",
    "MLPPolicy",
    "TabularPolicy",
    "CallablePolicy",
]


# ----------------------------------------------------------------------------- base class
def _u_max_array(u_max, n_act):
    if u_max is None:
        return None
    arr = finite_array(u_max, "u_max").reshape(-1)
    if arr.size == 1:
        arr = np.repeat(arr, n_act)
    if arr.shape != (n_act,) or np.any(arr <= 0):
        raise FerlValueError(f"u_max must be > 0, a scalar or ({n_act},), got {_show(u_max)}")
    return arr


def central_jacobian(fn, x0):
    """du/dx (n_u, n_x) of a batched map ``fn(x (M, n_x)) -> (M, n_u)`` at ``x0`` by central
    differences (step ``1e-6 (1 + |x0|)``), all 2 n_x points in one call."""
    h = 1e-6 * (1.0 + np.abs(x0))
    pts = np.concatenate([x0 + np.diag(h), x0 - np.diag(h)])
    u = np.asarray(fn(pts), dtype=float).reshape(len(pts), -1)
    return ((u[: x0.size] - u[x0.size:]) / (2 * h[:, None])).T


class Policy:
    """A deterministic static map from plant states to actions.

    Subclasses call ``_init_common(n_act, u_max, observation, metadata)`` and
    implement ``_act_obs(obs) -> (N, n_act)`` on observations; :meth:`act` (and
    a :class:`~ferl_ctrl.PolicyBank`) saturate what it returns at ``u_max``.

    Attributes
    ----------
    n_act : int
        Number of actions.
    u_max : ndarray of shape (n_act,) or None
        Symmetric action bound (actions lie in [-u_max, u_max]).
    observation : str
        Name of the observation function in :data:`~ferl_ctrl.OBSERVATIONS`.
    obs_dim : int or None
        Width of the observation (None when not known).
    metadata : dict
        Free JSON-serialisable data (centre, training config, seed, ...).

    Examples
    --------
    A damping law on the raw state, saturated at 5 N m:

    >>> import numpy as np
    >>> class Damping(Policy):
    ...     def __init__(self, gain, u_max):
    ...         self.gain = gain
    ...         self._init_common(1, u_max, "identity", {"gain": gain})
    ...     def _act_obs(self, obs):
    ...         return -self.gain * obs[:, 1:2]
    >>> pol = Damping(2.0, u_max=5.0)
    >>> pol(np.array([[0.1, 1.0], [0.1, 3.0]]))
    array([[-2.],
           [-5.]])
    >>> from ferl_ctrl import PolicyBank
    >>> PolicyBank([pol, Damping(1.0, u_max=5.0)]).act(np.array([[0.0, 3.0]]))[:, 0, 0]
    array([-5., -3.])
    """

    n_act = 1
    u_max = None
    observation = "identity"
    obs_dim = None

    def _init_common(self, n_act, u_max, observation, metadata):
        self.n_act = positive_int(n_act, "n_act")
        self.u_max = _u_max_array(u_max, self.n_act)
        self.observation = _check_observation(observation)
        if metadata is not None and not isinstance(metadata, dict):
            raise FerlArgument(f"metadata must be a dict, got {type(metadata).__name__}")
        self.metadata = dict(metadata or {})

    def observe(self, x):
        """Observation of states ``x`` (N, n_x), width checked."""
        real_check(x, "states")
        xb = np.asarray(x, dtype=float)
        if xb.ndim != 2:
            raise FerlDimension(f"states must have shape (N, n_x), got {xb.shape}")
        obs = observe(self.observation, xb)
        if self.obs_dim is not None and obs.shape[1] != self.obs_dim:
            raise FerlDimension(
                f"{type(self).__name__} takes observations of width {self.obs_dim} "
                f"({self.observation!r}), got width {obs.shape[1]} from states {xb.shape}"
            )
        return obs

    def act(self, x):
        """Actions (N, n_act) for plant states ``x`` (N, n_x) or (n_x,)."""
        xb = finite_array(x, "states")
        single = xb.ndim == 1
        out = np.asarray(self._act_obs(self.observe(xb[None] if single else xb)), dtype=float)
        _check_actions(out, self)
        out = self._clip(out)
        return out[0] if single else out

    def __call__(self, x, psi=None):
        """Same as :meth:`act`; ``psi`` is accepted (for rollout) and ignored."""
        return self.act(x)

    def act64(self, x, psi=None):
        """Actions in float64 (the float64 form where the policy has one, else :meth:`act`).

        What :func:`ferl_ctrl.create_controller_iosystem` evaluates, so that
        ``ct.linearize`` and ``ct.find_operating_point`` see a smooth map.
        """
        xb = finite_array(x, "states")
        single = xb.ndim == 1
        xb = xb[None] if single else xb
        try:
            obs = self.observe(xb)
            with torch.no_grad():
                out = self._torch_act_obs(torch.as_tensor(np.asarray(obs, np.float64)))
            out = np.asarray(out.numpy(), dtype=float)
        except NotImplementedError:
            out = self.act(xb)
        _check_actions(out, self)
        return out[0] if single else out

    def _clip(self, u):
        return u if self.u_max is None else np.clip(u, -self.u_max, self.u_max)

    def _torch_act_obs(self, obs):  # differentiable float64 version, where available
        raise NotImplementedError

    def jacobian(self, x, psi=None):
        """Jacobian du/dx (n_act, n_x) at one state (autograd or central differences)."""
        x0 = finite_array(x, "state").reshape(-1)
        try:
            xt = torch.tensor(x0[None], dtype=torch.float64)
            obs = OBSERVATIONS[self.observation](xt)
            if not isinstance(obs, torch.Tensor):
                raise NotImplementedError
            jac = torch.autograd.functional.jacobian(
                lambda v: self._torch_act_obs(OBSERVATIONS[self.observation](v[None]))[0], xt[0])
            return jac.detach().numpy().reshape(self.n_act, x0.size)
        except (NotImplementedError, TypeError, AttributeError, RuntimeError):
            return central_jacobian(self.act, x0)

    def __repr__(self):
        return (f"{type(self).__name__}(n_act={self.n_act}, obs_dim={self.obs_dim}, "
                f"observation={self.observation!r})")


def _check_actions(u, who):
    """Raise FerlValueError if actions are NaN/inf (overflow inside a policy)."""
    if not np.all(np.isfinite(u)):
        rows = np.flatnonzero(~np.all(np.isfinite(u.reshape(u.shape[0], -1)), axis=1)).tolist() \
            if u.ndim >= 1 and u.shape[0] else []
        raise FerlValueError(
            f"{who!r} produced non-finite actions for state rows {rows[:5]} (overflow "
            f"of its weights or gains on these states); accepted: finite actions"
        )


class LinearPolicy(Policy):
    """State feedback ``u = u_ref - K (o(x) - x_ref)``, saturated.

    Parameters
    ----------
    K : array_like, shape (n_act, obs_dim) or (obs_dim,)
        Gain (e.g. from ``ct.dlqr``).
    x_ref : array_like, shape (obs_dim,), optional
        Reference observation (zeros).
    u_ref : array_like, shape (n_act,), optional
        Feed-forward action (zeros).
    u_max : float or array_like, optional
        Saturation ``|u| <= u_max``.
    observation : str, optional
        Observation name (``"identity"``: the plant state).
    metadata : dict, optional

    Examples
    --------
    >>> pol = LinearPolicy([[300.0, 150.0]], u_max=50.0)
    >>> pol(np.array([[0.1, 0.0], [1.0, 0.0]]))
    array([[-30.],
           [-50.]])
    """

    def __init__(self, K, x_ref=None, u_ref=None, u_max=None, observation="identity",
                 metadata=None):
        K = finite_array(K, "K")
        K = K.reshape(1, -1) if K.ndim == 1 else K
        if K.ndim != 2 or K.shape[0] < 1 or K.shape[1] < 1:
            raise FerlDimension(f"K must have shape (n_act, obs_dim) with n_act >= 1 and "
                                f"obs_dim >= 1, got shape {K.shape}")
        self._init_common(K.shape[0], u_max, observation, metadata)
        self.K = K.copy()
        self.obs_dim = K.shape[1]
        self.x_ref = np.zeros(self.obs_dim) if x_ref is None else \
            finite_array(x_ref, "x_ref").reshape(-1)
        self.u_ref = np.zeros(self.n_act) if u_ref is None else \
            finite_array(u_ref, "u_ref").reshape(-1)
        if self.x_ref.shape != (self.obs_dim,) or self.u_ref.shape != (self.n_act,):
            raise FerlDimension(
                f"x_ref must have shape ({self.obs_dim},) and u_ref ({self.n_act},), got "
                f"{self.x_ref.shape} and {self.u_ref.shape}"
            )

    def _act_obs(self, obs):
        with np.errstate(over="ignore", invalid="ignore"):     # overflow: checked by act
            return self._clip(self.u_ref - (obs - self.x_ref) @ self.K.T)

    def _torch_act_obs(self, obs):
        u = torch.as_tensor(self.u_ref) - (obs - torch.as_tensor(self.x_ref)) @ \
            torch.as_tensor(self.K).T
        if self.u_max is not None:
            m = torch.as_tensor(self.u_max)
            u = torch.maximum(torch.minimum(u, m), -m)
        return u


class MLPPolicy(Policy):
    """A multilayer perceptron evaluated in float32 without autograd.

    Parameters
    ----------
    weights : list of array_like or torch.Tensor
        ``W_i`` of shape (out_i, in_i), torch's ``nn.Linear`` layout.
    biases : list of array_like or torch.Tensor
        ``b_i`` of shape (out_i,).
    hidden_activation : {"relu", "tanh", "identity"}, optional
        Activation after every layer but the last.
    output_activation : {"tanh", "identity"}, optional
        ``"tanh"``: the output is ``u_max * tanh(z)`` (the paper's actor);
        ``"identity"``: ``z``, clipped to ``u_max`` when given.
    u_max : float or array_like, optional
        Action bound; required with ``output_activation="tanh"``.
    observation : str, optional
        Observation name (the paper's ``[cos θ, sin θ, θ̇]`` by default).
    metadata : dict, optional

    Examples
    --------
    >>> pol = MLPPolicy([np.ones((4, 3)), np.ones((1, 4))], [np.zeros(4), np.zeros(1)],
    ...                 u_max=30.0)
    >>> pol.act(np.array([[0.0, 0.0]])).round(2)             # 30 tanh(4)
    array([[29.98]])
    """

    def __init__(self, weights, biases, hidden_activation="relu", output_activation="tanh",
                 u_max=None, observation="pendulum_cos_sin", metadata=None):
        for what, seq in (("weights", weights), ("biases", biases)):
            if isinstance(seq, (np.ndarray, torch.Tensor, str)) or not hasattr(seq, "__len__"):
                raise FerlArgument(f"{what} must be a list of per-layer arrays, got "
                                   f"{type(seq).__name__}")
        if len(weights) != len(biases) or len(weights) == 0:
            raise FerlDimension(
                f"weights and biases must be non-empty lists of one length, got "
                f"{len(weights)} and {len(biases)}"
            )
        Ws, bs = [], []
        for i, (W, b) in enumerate(zip(weights, biases)):
            W = W.detach().cpu().numpy() if isinstance(W, torch.Tensor) else W
            b = b.detach().cpu().numpy() if isinstance(b, torch.Tensor) else b
            W, b = finite_array(W, f"weights[{i}]"), finite_array(b, f"biases[{i}]")
            if W.ndim != 2 or b.shape != (W.shape[0],) or min(W.shape, default=0) < 1 or \
                    (i > 0 and W.shape[1] != Ws[-1].shape[0]):
                raise FerlDimension(
                    f"layer {i}: weight shape {W.shape} and bias shape {b.shape} do not chain "
                    f"(W_i must be (out, in) with in = previous out, b_i (out,))"
                )
            f32 = float(np.finfo(np.float32).max)
            for what, arr in ((f"weights[{i}]", W), (f"biases[{i}]", b)):
                if np.any(np.abs(arr) > f32):
                    raise FerlValueError(
                        f"{what} has values beyond the float32 range (|v| <= {f32:.3g}) the "
                        f"policy is evaluated in, e.g. {_show(arr[np.abs(arr) > f32][:1])}"
                    )
            Ws.append(W)
            bs.append(b)
        self.hidden_activation = choice(hidden_activation, "hidden_activation", (*ACTIVATIONS,))
        self.output_activation = choice(output_activation, "output_activation",
                                        ("tanh", "identity"))
        if output_activation == "tanh" and u_max is None:
            raise FerlValueError("u_max is required with output_activation='tanh'")
        self._init_common(Ws[-1].shape[0], u_max, observation, metadata)
        self.obs_dim = Ws[0].shape[1]
        self.weights64, self.biases64 = Ws, bs
        self.weights = [torch.tensor(W, dtype=torch.float32) for W in Ws]
        self.biases = [torch.tensor(b, dtype=torch.float32) for b in bs]

    @property
    def layer_shapes(self):
        """Shapes (out, in) of the weight matrices."""
        return tuple(tuple(W.shape) for W in self.weights64)

    @classmethod
    def from_module(cls, module, u_max=None, observation="pendulum_cos_sin", metadata=None):
        """Build from a ``torch.nn.Sequential`` of Linear and ReLU/Tanh layers."""
        names = {torch.nn.ReLU: "relu", torch.nn.Tanh: "tanh", torch.nn.Identity: "identity"}
        if not isinstance(module, torch.nn.Module) or not hasattr(module, "__iter__"):
            raise FerlArgument(f"from_module needs a torch.nn.Sequential of Linear and "
                               f"ReLU/Tanh layers, got {type(module).__name__}")
        Ws, bs, acts = [], [], []
        for layer in module:
            if isinstance(layer, torch.nn.Linear):
                if len(acts) < len(Ws):
                    acts.append("identity")
                Ws.append(layer.weight)
                bs.append(layer.bias if layer.bias is not None else
                          torch.zeros(layer.out_features))
            elif type(layer) in names and len(acts) < len(Ws):
                acts.append(names[type(layer)])
            else:
                raise FerlArgument(f"from_module supports Linear, ReLU, Tanh; got {layer!r}")
        if not Ws:
            raise FerlArgument(f"from_module needs at least one Linear layer, got {module!r}")
        out_act = acts[-1] if len(acts) == len(Ws) else "identity"
        hidden = set(acts[: len(Ws) - 1]) or {"relu"}
        if len(hidden) != 1 or out_act not in ("tanh", "identity"):
            raise FerlArgument(f"unsupported activation pattern {acts!r}")
        return cls(Ws, bs, hidden.pop(), out_act, u_max=u_max, observation=observation,
                   metadata=metadata)

    def _act_obs(self, obs):
        with torch.inference_mode():
            u = mlp_forward(torch.as_tensor(np.ascontiguousarray(obs, dtype=np.float32)),
                            zip(self.weights, self.biases), lambda h, W, b: torch.addmm(b, h, W.T),
                            ACTIVATIONS[self.hidden_activation][0]).double().numpy()
        out = self.u_max * np.tanh(u) if self.output_activation == "tanh" else self._clip(u)
        if not np.all(np.isfinite(out)):        # float32 overflow: redo in float64
            with torch.no_grad():
                out = self._torch_act_obs(torch.as_tensor(np.asarray(obs, np.float64))).numpy()
        return out

    def _torch_act_obs(self, obs):
        h = mlp_forward(obs, zip(self.weights64, self.biases64),
                        lambda h, W, b: h @ torch.as_tensor(W).T + torch.as_tensor(b),
                        ACTIVATIONS[self.hidden_activation][1])
        if self.output_activation == "tanh":
            return torch.as_tensor(self.u_max) * torch.tanh(h)
        if self.u_max is not None:
            m = torch.as_tensor(self.u_max)
            h = torch.maximum(torch.minimum(h, m), -m)
        return h


class TabularPolicy(Policy):
    """Greedy action of a Q-table over a discretised observation.

    Parameters
    ----------
    q_table : array_like, shape (n_0, ..., n_{D-1}, n_actions)
        Action values per cell.
    bins : sequence of D arrays
        Cell edges per observation axis, ``len(bins[d]) == n_d + 1`` (see
        :func:`~ferl_ctrl.observations.discretize`).
    actions : array_like, shape (n_actions,)
        The torque of each discrete action.
    observation : str, optional
        Observation name (``[wrap θ, θ̇]`` by default).
    metadata : dict, optional

    Examples
    --------
    >>> q = np.array([[1.0, 0.0], [0.0, 1.0]])          # 2 cells x 2 actions
    >>> pol = TabularPolicy(q[:, None], [[-4, 0, 4], [-9, 9]], [-10.0, 10.0])
    >>> pol(np.array([[-1.0, 0.0], [1.0, 0.0]]))
    array([[-10.],
           [ 10.]])
    """

    def __init__(self, q_table, bins, actions, observation="pendulum_wrap", metadata=None):
        q = finite_array(q_table, "q_table")
        if isinstance(bins, (str, bytes, np.ndarray)) or not hasattr(bins, "__iter__"):
            raise FerlArgument(f"bins must be a sequence of D arrays of cell edges (one per "
                               f"observation axis), got {_show(bins)}")
        self.bins = [finite_array(e, f"bins[{d}]").reshape(-1) for d, e in enumerate(bins)]
        self.actions = finite_array(actions, "actions").reshape(-1)
        cells = tuple(len(e) - 1 for e in self.bins)
        if q.shape != cells + (self.actions.size,) or min(cells, default=0) < 1:
            raise FerlDimension(
                f"q_table must have shape {cells + (self.actions.size,)} (cells per axis from "
                f"the bin edges, then actions), got {q.shape}"
            )
        if any(np.any(np.diff(e) <= 0) for e in self.bins):
            raise FerlValueError("bin edges must be strictly increasing")
        self._init_common(1, np.max(np.abs(self.actions)) or None, observation, metadata)
        self.q_table = q
        self.obs_dim = len(self.bins)
        self._greedy = self.actions[np.argmax(q, axis=-1)]

    def _act_obs(self, obs):
        idx = discretize(obs, self.bins)
        return self._greedy[tuple(idx.T)][:, None]


class CallablePolicy(Policy):
    """Wrap a function ``fn(obs_batch) -> u_batch`` as a policy.

    Parameters
    ----------
    fn : callable
        Maps observations (N, obs_dim) to actions (N, n_act) or (N,).
    n_act : int
        Number of actions.
    u_max : float or array_like, optional
        Saturation applied to the result.
    observation : str, optional
        Observation applied before ``fn`` (the state itself by default).
    obs_dim : int, optional
        Expected observation width, checked when given.
    metadata : dict, optional

    Examples
    --------
    >>> pol = CallablePolicy(lambda x: -10.0 * x[:, 0], n_act=1, u_max=5.0)
    >>> pol(np.array([[0.1, 0.0], [2.0, 1.0]]))
    array([[-1.],
           [-5.]])
    """

    def __init__(self, fn, n_act, u_max=None, observation="identity", obs_dim=None,
                 metadata=None):
        if not callable(fn):
            raise FerlArgument(f"fn must be callable, got {type(fn).__name__}")
        self._init_common(n_act, u_max, observation, metadata)
        self.fn = fn
        self.obs_dim = None if obs_dim is None else positive_int(obs_dim, "obs_dim")

    def _act_obs(self, obs):
        u = self.fn(obs)
        real_check(u, "fn(obs)")
        u = np.asarray(u, dtype=float)
        if u.ndim == 1 and self.n_act == 1:
            u = u[:, None]
        if u.shape != (obs.shape[0], self.n_act):
            raise FerlDimension(
                f"fn returned shape {u.shape}; expected ({obs.shape[0]}, {self.n_act})"
            )
        return self._clip(u)


for _name, _cls in (("mlp", MLPPolicy), ("linear", LinearPolicy), ("tabular", TabularPolicy)):
    register_kind(_name, _cls)
del _name, _cls
