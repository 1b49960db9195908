"""Policies as static maps of the plant state, and the batched bank.

A :class:`Policy` maps plant states ``x`` (N, n_x) to actions (N, n_act): it
applies its own observation function first (looked up by name in
:data:`~ferl_ctrl.OBSERVATIONS`, so a saved policy records only the name) and knows its
action bounds.  :class:`PolicyBank` evaluates K policies on N states in one
call; same-architecture MLPs are stacked and run as batched matmuls in
float32 (hand-written because the stacking is the method's hot path: torch
offers no "K different small MLPs" layer).  Persistence is data only:
weights in safetensors, everything else in JSON, so loading never runs code.

.. math::

    \\pi_i(x) = u_{\\max} \\tanh\\big(W_L\\,\\sigma(\\dots\\sigma(W_1\\,o(x) + b_1)
    \\dots) + b_L\\big), \\qquad o(x) = [\\cos\\theta, \\sin\\theta, \\dot\\theta]
"""

import numpy as np
import torch

from ._policy_io import load_bank, register_kind, save_bank
from ._threads import torch_threads
from .checks import _show, batch, choice, finite_array, positive_int, real_check
from .exceptions import FerlArgument, FerlDimension, FerlValueError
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
    "PolicyBank",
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
    a :class:`PolicyBank`) saturate what it returns at ``u_max``.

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


_ACTIVATIONS = {   # name: (torch in place, torch differentiable, numpy in place)
    "relu": (torch.relu_, torch.relu, lambda h: np.maximum(h, 0.0, out=h)),
    "tanh": (torch.tanh_, torch.tanh, lambda h: np.tanh(h, out=h)),
    "identity": (lambda h: h,) * 3,
}


def mlp_forward(x, layers, affine, hidden):
    """The actor network: affine layers, an activation between them.

    The one definition of the MLP actor: the DDPG trainer's stacked actor
    (and critic branch), :class:`MLPPolicy` and :class:`PolicyBank` at each
    precision pass their arithmetic (kernel, layout, dtype) as ``affine`` and
    ``hidden``; the output head (``u_max tanh z`` or a clip) is theirs.

    Parameters
    ----------
    x : array_like or torch.Tensor
        Input of the first layer.
    layers : iterable of tuple
        Per layer, the arguments of ``affine`` after its input, e.g. ``(W, b)``.
    affine : callable
        ``affine(h, *layer)``: the layer's affine map of ``h``.
    hidden : callable
        The activation of every layer's output but the last.

    Returns
    -------
    z : array_like or torch.Tensor
        The last layer's output (before the head).

    Examples
    --------
    >>> layers = [(np.array([[1.0], [-1.0]]), 0.5), (np.array([[2.0]]), 0.0)]
    >>> mlp_forward(np.array([[2.0, 3.0]]), layers, lambda h, W, b: h @ W + b,
    ...             lambda h: np.maximum(h, 0.0))                # relu(2 - 3 + 0.5) = 0
    array([[0.]])
    """
    layers = iter(layers)
    h = affine(x, *next(layers))
    for layer in layers:
        h = affine(hidden(h), *layer)
    return h


def _mm_into(h, W, out=None):
    """The bank's folded layer ``W h`` into ``out`` (none: bfloat16's last, in float32)."""
    if W.dim() == 2:
        torch.mm(W, h, out=out.view(-1, h.shape[1]))
        return out
    return torch.bmm(W, h, out=out) if out is not None else torch.bmm(W, h.float())


def _affine64(h, WT, b):
    """The bank's float64 layer, biases added; the first: one matmul, viewed (K, N, out)."""
    if h.ndim == 2:
        return (h @ WT + b.reshape(-1)).reshape(len(h), *b.shape).transpose(1, 0, 2)
    h = np.matmul(h, WT)
    h += b
    return h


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
        self.hidden_activation = choice(hidden_activation, "hidden_activation", (*_ACTIVATIONS,))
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
                            _ACTIVATIONS[self.hidden_activation][0]).double().numpy()
        out = self.u_max * np.tanh(u) if self.output_activation == "tanh" else self._clip(u)
        if not np.all(np.isfinite(out)):        # float32 overflow: redo in float64
            with torch.no_grad():
                out = self._torch_act_obs(torch.as_tensor(np.asarray(obs, np.float64))).numpy()
        return out

    def _torch_act_obs(self, obs):
        h = mlp_forward(obs, zip(self.weights64, self.biases64),
                        lambda h, W, b: h @ torch.as_tensor(W).T + torch.as_tensor(b),
                        _ACTIVATIONS[self.hidden_activation][1])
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


# ----------------------------------------------------------------------------- the bank
class _MLPStack:
    """Same-architecture MLPs evaluated together (float32, column layout).

    Biases are folded into the matmuls: the input carries a row of ones and
    every hidden layer a constant row (its activation of 1), so each layer is
    one ``mm``/``bmm`` into a preallocated buffer, then one in-place
    activation: no bias adds, no copies, no loop over policies.
    """

    def __init__(self, pols):
        K = len(pols)
        self.K, self.n_act, self.n_in = K, pols[0].n_act, pols[0].obs_dim
        self.hidden = pols[0].hidden_activation
        self.tanh = pols[0].output_activation == "tanh"
        c = {"relu": 1.0, "identity": 1.0, "tanh": float(np.tanh(1.0))}[self.hidden]
        L = len(pols[0].weights64)
        mats, self.layers64 = [], []
        for i in range(L):
            W = np.stack([p.weights64[i] for p in pols])                       # (K, out, in)
            b = np.stack([p.biases64[i] for p in pols])                        # (K, out)
            # float64, unfolded (row layout): the exact path (python-control, linearisation)
            self.layers64.append((np.ascontiguousarray(np.concatenate(W).T), b) if i == 0 else
                                 (np.ascontiguousarray(W.transpose(0, 2, 1)), b[:, None, :]))
            scale = 1.0 if i == 0 else 1.0 / c          # previous constant row holds c
            blk = np.concatenate([W, b[..., None] * scale], axis=2)
            if i < L - 1:                               # constant row: pre-activation 1
                one = np.zeros((K, 1, blk.shape[2]))
                one[:, 0, -1] = scale
                blk = np.concatenate([blk, one], axis=1)
            mats.append(blk)
        self.W0 = torch.tensor(mats[0].reshape(-1, mats[0].shape[2]), dtype=torch.float32)
        self.Ws = [torch.tensor(m, dtype=torch.float32) for m in mats[1:]]
        self.rows = [m.shape[1] for m in mats]
        umax = [p.u_max if p.u_max is not None else np.full(self.n_act, np.inf) for p in pols]
        self.u_max = np.stack(umax)[:, None, :]                             # (K, 1, n_act)
        self._n = None
        self.flops_per_row = 2.0 * K * sum(a * b for b, a in pols[0].layer_shapes)

    def _layers(self, n, precision):
        """Per layer (weights, output buffer) for n columns; the last n's kept."""
        if self._n != n:
            self._obs = np.ones((self.n_in + 1, n), dtype=np.float32)
            self._obs_t = torch.from_numpy(self._obs)
            bufs = [torch.empty(self.K, r, n) for r in self.rows]
            self._cache = {"float32": [(self.W0, bufs[0]), *zip(self.Ws, bufs[1:])]}
            self._n = n
        if precision not in self._cache:   # bfloat16 inner layers, first and last float32
            bufs = [torch.empty(self.K, r, n, dtype=torch.bfloat16) for r in self.rows[1:-1]]
            self._cache[precision] = [self._cache["float32"][0],
                                      *zip([W.to(torch.bfloat16) for W in self.Ws[:-1]], bufs),
                                      *((W,) for W in self.Ws[-1:])]
        return self._cache[precision]

    def act(self, obs, precision="float32"):
        """Actions (K, N, n_act) float64 from observations (N, n_in).

        ``precision``: ``"float32"`` (batched torch matmuls), ``"float64"``
        (numpy, exact: the python-control path) or ``"bfloat16"`` (the
        inner layers' torch matmuls in bfloat16, the first and last layers in
        float32; fast on AMX/AVX512-BF16 CPUs).
        """
        if precision == "float64":
            return self._act64(obs)
        n, act = obs.shape[0], _ACTIVATIONS[self.hidden][0]
        with torch.inference_mode(), torch_threads(self.flops_per_row * n,
                                                   (id(self), n, precision)):
            layers = self._layers(n, precision)
            np.copyto(self._obs[: self.n_in], obs.T)
            h = mlp_forward(self._obs_t, layers, _mm_into, act if precision == "float32"
                            else lambda h: act(h).to(torch.bfloat16))
            if self.tanh:
                torch.tanh_(h)
            z = h.transpose(1, 2).numpy().astype(np.float64)
        return z * self.u_max if self.tanh else np.clip(z, -self.u_max, self.u_max)

    def _act64(self, obs):
        """The exact path: float64 numpy, biases added (no folding), any N."""
        with np.errstate(over="ignore", invalid="ignore"):
            h = mlp_forward(np.asarray(obs, dtype=np.float64), self.layers64, _affine64,
                            _ACTIVATIONS[self.hidden][2])
            if self.tanh:
                return np.tanh(h) * self.u_max
        return np.clip(h, -self.u_max, self.u_max)


_NONE = np.empty(0, dtype=int)
PRECISIONS = ("float32", "float64", "bfloat16")


class PolicyBank:
    """K policies evaluated on N states in one call.

    Parameters
    ----------
    policies : sequence of Policy
        All with the same ``n_act``.  MLPs with the same layer shapes,
        activations and observation are stacked (batched matmuls); linear
        policies with the same observation are stacked likewise.

    Examples
    --------
    >>> bank = PolicyBank([LinearPolicy([[1.0, 0.0]]), LinearPolicy([[2.0, 0.0]])])
    >>> bank.act(np.array([[1.0, 0.0]]))[:, :, 0]
    array([[-1.],
           [-2.]])
    """

    def __init__(self, policies):
        if isinstance(policies, Policy) or not hasattr(policies, "__iter__"):
            raise FerlArgument(
                f"PolicyBank takes a sequence of Policy objects, got {type(policies).__name__}"
                + (" (wrap a single policy in a list: PolicyBank([policy]))"
                   if isinstance(policies, Policy) else "")
            )
        policies = list(policies)
        if not policies:
            raise FerlValueError("PolicyBank needs at least one policy")
        for i, p in enumerate(policies):
            if not isinstance(p, Policy):
                raise FerlArgument(f"policies[{i}] must be a Policy, got {type(p).__name__}")
        n_acts = {p.n_act for p in policies}
        if len(n_acts) != 1:
            raise FerlDimension(f"all policies must have one n_act, got {sorted(n_acts)}")
        self.policies = policies
        self.n_act = policies[0].n_act
        self._build_groups()

    def _build_groups(self):
        groups = {}
        for i, p in enumerate(self.policies):
            if isinstance(p, MLPPolicy):
                key = ("mlp", p.layer_shapes, p.hidden_activation, p.output_activation,
                       p.observation)
            elif isinstance(p, LinearPolicy):
                key = ("linear", p.K.shape, p.observation)
            else:
                key = ("single", i)
            groups.setdefault(key, []).append(i)
        self._groups = []
        for key, idx in groups.items():
            pols = [self.policies[i] for i in idx]
            if key[0] == "mlp":
                impl = _MLPStack(pols)
            elif key[0] == "linear":
                impl = (np.stack([p.K for p in pols]), np.stack([p.x_ref for p in pols]),
                        np.stack([p.u_ref for p in pols]),
                        np.stack([p.u_max if p.u_max is not None else
                                  np.full(self.n_act, np.inf) for p in pols]))
            else:
                impl = pols[0]
            self._groups.append((key[0], np.array(idx), pols[0].observation, impl))
        self._out = {}

    def __len__(self):
        return len(self.policies)

    def __getitem__(self, i):
        return self.policies[i]

    def __iter__(self):
        return iter(self.policies)

    @property
    def u_max(self):
        """Per-policy action bounds (K, n_act), inf where unbounded."""
        return np.stack([p.u_max if p.u_max is not None else np.full(self.n_act, np.inf)
                         for p in self.policies])

    @property
    def metadata(self):
        """List of the policies' metadata dicts."""
        return [p.metadata for p in self.policies]

    def act(self, x, precision="float32"):
        """Actions of every policy, shape (K, N, n_act), for states ``x`` (N, n_x).

        Parameters
        ----------
        x : array_like, (N, n_x)
            Plant states.
        precision : {"float32", "float64", "bfloat16"}, optional
            Arithmetic of the stacked MLPs: ``"float32"`` (batched torch
            matmuls, the rollout default), ``"float64"`` (numpy, exact to
            rounding: what python-control blocks and linearisations use) or
            ``"bfloat16"`` (torch matmuls in bfloat16, fastest for thousands
            of plants on CPUs with AMX or AVX512-BF16; actions within about
            1 % of the float32 ones).  Other policies always run in float64.
        """
        if precision not in PRECISIONS:
            choice(precision, "precision", PRECISIONS)
        xb, _ = batch(x, np.shape(x)[-1] if np.ndim(x) else 1, "states")
        n = xb.shape[0]
        if n == 0:
            return np.empty((len(self.policies), 0, self.n_act))
        out = self._out.get(n)
        if out is None:
            out = self._out = {n: np.empty((len(self.policies), n, self.n_act))}
            out = out[n]
        obs_cache = {}
        bad = _NONE
        for kind, idx, obs_name, impl in self._groups:
            if obs_name not in obs_cache:
                obs_cache[obs_name] = observe(obs_name, xb)
            obs = obs_cache[obs_name]
            if kind == "mlp":
                if obs.shape[1] != impl.n_in:
                    raise FerlDimension(f"MLPs take observations of width {impl.n_in} "
                                        f"({obs_name!r}), got width {obs.shape[1]} from "
                                        f"states {xb.shape}")
                out[idx] = impl.act(obs, precision)
            elif kind == "linear":
                K, x_ref, u_ref, u_max = impl
                if obs.shape[1] != K.shape[2]:
                    raise FerlDimension(f"linear policies take observations of width "
                                        f"{K.shape[2]} ({obs_name!r}), got width "
                                        f"{obs.shape[1]} from states {xb.shape}")
                with np.errstate(over="ignore", invalid="ignore"):   # checked below
                    u = u_ref[:, None, :] - (obs[None] - x_ref[:, None, :]) @ \
                        K.transpose(0, 2, 1)
                out[idx] = np.clip(u, -u_max[:, None, :], u_max[:, None, :])
            else:
                out[idx[0]] = impl._clip(np.asarray(impl._act_obs(impl.observe(xb)), float))
        if not np.isfinite(out).all():
            bad = np.flatnonzero(~np.all(np.isfinite(out), axis=(1, 2)))
            for j in bad:                       # MLPs: float32 overflow, redo in float64
                p = self.policies[j]
                if isinstance(p, MLPPolicy):
                    out[j] = p._act_obs(observe(p.observation, xb))
            bad = np.flatnonzero(~np.all(np.isfinite(out), axis=(1, 2)))
        if bad.size:
            raise FerlValueError(
                f"PolicyBank: policies {bad[:5].tolist()} produced non-finite actions "
                f"(overflow of their weights or gains); accepted: finite actions"
            )
        return out.copy()

    def _act64(self, xb):
        """``act(xb, "float64")`` without the input checks (xb: finite (N, n_x) float)."""
        out = np.empty((len(self.policies), xb.shape[0], self.n_act))
        obs_cache = {}
        for kind, idx, obs_name, impl in self._groups:
            obs = obs_cache.get(obs_name)
            if obs is None:
                obs = obs_cache[obs_name] = observe(obs_name, xb)
            if kind != "mlp" or obs.shape[1] != impl.n_in:
                return self.act(xb, "float64")    # not MLPs, or a width error: the full path
            out[idx] = impl._act64(obs)
        if not np.isfinite(out).all():
            return self.act(xb, "float64")              # overflow: redo and report there
        return out

    def jacobians(self, x):
        """Per-policy Jacobians du/dx at one state, shape (K, n_act, n_x)."""
        return np.stack([p.jacobian(x) for p in self.policies])

    def save(self, path, metadata=None):
        """Write the bank to directory ``path`` (safetensors + JSON), atomically.

        Everything is validated and encoded before anything is written (a
        NaN in ``metadata`` raises and leaves no trace); the files go into a
        fresh hidden folder next to ``path`` that is then swapped in, so a
        reader sees the old or the new bank, never a mix.  An existing
        ``path`` must be empty or a bank (it is replaced entirely), and not a
        symbolic link (refused: nothing is written through a link).  The old
        version is deleted only inside the folder swapped out, and hidden
        ``.NAME.tmp-PID-*`` folders of writers that died are removed.

        Parameters
        ----------
        path : str or os.PathLike
        metadata : dict, optional
            JSON data (finite numbers, str, bool, None, lists, dicts, arrays).

        Raises
        ------
        FerlValueError
            Non-finite metadata, or ``path`` is a file, a symbolic link or a
            folder that is not a bank, or cannot be written.
        FerlArgument
            Metadata that is not JSON data, or a policy that is code
            (:class:`CallablePolicy`).
        """

        save_bank(self, path, metadata)

    @classmethod
    def load(cls, path):
        """Read a bank written by :meth:`save`; never executes code.

        Reads one consistent version (a concurrent :meth:`save` is seen
        entirely or not at all) and verifies the weights' SHA-256.  Floating
        weights of any width (float16/32/64) are converted to the policy's
        compute type (float32 for MLPs, float64 otherwise), so a policy and
        the bank act alike; integer or bool tensors are refused.  Files are
        read only from inside ``path`` (a symbolic link out of it is refused),
        must be regular files (not a FIFO or device) and are read with a size
        cap (64 MiB of JSON, 4 GiB of weights).

        Raises
        ------
        FerlValueError, FerlDimension
            Missing folder or files, invalid JSON, a hash mismatch, a file
            that is not safetensors (e.g. a pickle), a non-float tensor, a
            malformed policy spec, or a file that leads out of the folder, is
            not a regular file, is too large or unreadable; the message names
            the file.
        """

        return load_bank(cls, path)

    def __repr__(self):
        """A few lines: K and the policy types, the centres' span, learner and sample time.

        Examples
        --------
        >>> import ferl_ctrl as fc
        >>> fc.pretrained.load("pendulum-c10").bank
        PolicyBank(K=10, n_act=1, types=['MLPPolicy'])
          centres: l in [6.27, 7.73], m in [0.772, 2.23]
          trained: ddpg on pendulum-swingup
        """
        kinds = sorted({type(p).__name__ for p in self.policies})
        lines = [f"PolicyBank(K={len(self)}, n_act={self.n_act}, types={kinds})"]
        metas = [p.metadata if isinstance(getattr(p, "metadata", None), dict) else {}
                 for p in self.policies]
        spaces = [m["space"] for m in metas if isinstance(m.get("space"), dict)]
        centres = [m["center"] for m in metas if isinstance(m.get("center"), dict)]
        if spaces:
            lines.append(f"  box: {_box_text(spaces[0])}")
        elif centres and len(centres) == len(metas):
            names = list(centres[0])
            try:
                span = {n: (min(float(c[n]) for c in centres), max(float(c[n]) for c in centres))
                        for n in names}
            except (KeyError, TypeError, ValueError):
                span = None
            if span:
                lines.append(f"  {'centre' if len(centres) == 1 else 'centres'}: "
                             f"{_box_text(span)}")
        trained = _common(metas, "algo"), _common(metas, "task"), _common(metas, "dt")
        if any(v is not None for v in trained):
            algo, task, dt = trained
            text = " on ".join(str(v) for v in (algo, task) if v is not None)
            if isinstance(dt, (int, float)):
                text += (", " if text else "") + f"dt = {dt:g} s"
            lines.append(f"  trained: {text}")
        return "\n".join(lines)


def _common(metas, key):
    """The value of ``key`` all metadata dicts agree on (None if absent or differing)."""
    values = {repr(m.get(key)) for m in metas}
    return metas[0].get(key) if metas and len(values) == 1 else None


def _box_text(bounds, digits=3):
    """``{"l": (6, 8), "m": (0.5, 2.5)}`` as ``"l in [6, 8], m in [0.5, 2.5]"`` (for reprs)."""
    return ", ".join(f"{n} in [{float(lo):.{digits}g}, {float(hi):.{digits}g}]"
                     for n, (lo, hi) in bounds.items())


for _name, _cls in (("mlp", MLPPolicy), ("linear", LinearPolicy), ("tabular", TabularPolicy)):
    register_kind(_name, _cls)
del _name, _cls
