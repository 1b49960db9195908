"""The MLP actor's forward pass, alone and stacked: one definition for every precision.

:func:`mlp_forward` is the one definition of the actor network; the DDPG
trainer's stacked actor (:mod:`ferl_ctrl.rl.stacked`), :class:`~ferl_ctrl.MLPPolicy`
and :class:`MLPStack` pass it their arithmetic.  :class:`MLPStack` evaluates K
same-architecture MLPs on N observations in one batched pass per layer, the hot
path of :class:`~ferl_ctrl.PolicyBank` (hand-written because torch offers no "K
different small MLPs" layer).
"""

import numpy as np
import torch

from ._threads import torch_threads

__all__ = ["ACTIVATIONS", "mlp_forward", "MLPStack"]


ACTIVATIONS = {   # name: (torch in place, torch differentiable, numpy in place)
    "relu": (torch.relu_, torch.relu, lambda h: np.maximum(h, 0.0, out=h)),
    "tanh": (torch.tanh_, torch.tanh, lambda h: np.tanh(h, out=h)),
    "identity": (lambda h: h,) * 3,
}


def mlp_forward(x, layers, affine, hidden):
    """The actor network: affine layers, an activation between them.

    The one definition of the MLP actor: the DDPG trainer's stacked actor
    (and critic branch), :class:`~ferl_ctrl.MLPPolicy` and :class:`MLPStack` at each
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


class MLPStack:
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
        n, act = obs.shape[0], ACTIVATIONS[self.hidden][0]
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
                            ACTIVATIONS[self.hidden][2])
            if self.tanh:
                return np.tanh(h) * self.u_max
        return np.clip(h, -self.u_max, self.u_max)
