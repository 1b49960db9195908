"""Stacked networks of lock-step DDPG: K agents' layers as batched matmuls, and Adam.

Every weight tensor carries a leading agent axis ``(K, in, out)``; one layer of
all K agents is one ``torch.baddbmm``.  The actor is the deployed
:class:`~ferl_ctrl.MLPPolicy`'s network (:func:`ferl_ctrl.mlp.mlp_forward`); the
critic is the paper's two-branch network.  Adam is written out here (the same
update as ``torch.optim.Adam``) because its state must live on the stacked
tensors and be sliced when agents finish; Adam is elementwise, so one Adam over
stacked parameters is exactly K Adams.
"""

import math

import torch

from ..mlp import mlp_forward

__all__ = ["stacked_linear", "actor", "critic", "layer_shapes", "init_agent", "StackedAdam"]


def stacked_linear(x, w, b):
    """One stacked dense layer: x (K, B, in) @ w (K, in, out) + b (K, 1, out).

    A stack of one goes through torch's batched kernel as a stack of two:
    torch routes a batch of one matrix to another kernel whose rounding
    differs, and an agent's arithmetic must not depend on how many agents
    share its group (serial and parallel executors give bit-identical banks).
    """
    if x.shape[0] == 1:
        return torch.baddbmm(b.expand(2, -1, -1), x.expand(2, -1, -1), w.expand(2, -1, -1))[:1]
    return torch.baddbmm(b, x, w)


def actor(p, obs, n_layers):
    """Stacked actor (MLPPolicy's network, ReLU): linear output z; returns (tanh z, z)."""
    z = mlp_forward(obs, [(p[f"actor.W{i}"], p[f"actor.b{i}"]) for i in range(n_layers)],
                    stacked_linear, torch.relu)
    return torch.tanh(z), z


def critic(p, obs, act, n_obs_layers):
    """Stacked two-branch critic (paper): obs 200 -> ReLU -> 100, act 100, sum, ReLU, linear."""
    h = mlp_forward(obs, [(p[f"critic.W{i}"], p[f"critic.b{i}"]) for i in range(n_obs_layers)],
                    stacked_linear, torch.relu)
    h = torch.relu(h + stacked_linear(act, p["critic.Wa"], p["critic.ba"]))
    return stacked_linear(h, p["critic.Wq"], p["critic.bq"])[..., 0]


def layer_shapes(cfg, n_obs, n_act):
    """``{name: shape}`` of one agent's actor and critic tensors (``actor.W0``, ...,
    ``critic.Wq``) for a :class:`~ferl_ctrl.rl.DDPGConfig` and the observation and action
    sizes."""
    actor = [n_obs, *cfg.actor_hidden, n_act]
    shapes = {}
    for i in range(len(actor) - 1):
        shapes[f"actor.W{i}"] = (actor[i], actor[i + 1])
        shapes[f"actor.b{i}"] = (1, actor[i + 1])
    crit = [n_obs, *cfg.critic_obs_hidden]
    for i in range(len(crit) - 1):
        shapes[f"critic.W{i}"] = (crit[i], crit[i + 1])
        shapes[f"critic.b{i}"] = (1, crit[i + 1])
    shapes["critic.Wa"] = (n_act, crit[-1])
    shapes["critic.ba"] = (1, crit[-1])
    shapes["critic.Wq"] = (crit[-1], 1)
    shapes["critic.bq"] = (1, 1)
    return shapes


def init_agent(rng, shapes, n_critics):
    """PyTorch's default nn.Linear init, U(-1/sqrt(fan_in), 1/sqrt(fan_in)), from numpy."""
    out = {}
    fan_in = {}
    for name, shape in shapes.items():
        if ".W" in name:
            fan_in[name.replace(".W", ".b")] = shape[0]
    for c in range(n_critics if n_critics > 1 else 1):
        for name, shape in shapes.items():
            if c > 0 and not name.startswith("critic"):
                continue
            fi = shape[0] if ".W" in name else fan_in[name]
            bound = 1.0 / math.sqrt(fi)
            out.setdefault(name, []).append(rng.uniform(-bound, bound, shape))
    return out


class StackedAdam:
    """Adam on stacked tensors (``torch.optim.Adam``'s update, sliceable).

    By default the step is a handful of ``torch._foreach`` calls over all
    tensors (instead of seven elementwise ops per tensor): elementwise, so an
    agent's result does not depend on how many agents are stacked with it.
    ``fused=True`` calls torch's fused CPU Adam kernel (``torch._fused_adam_``,
    what ``torch.optim.Adam(fused=True)`` calls), about 3x faster again for
    the optimiser step (~15 % of a whole update), but its vectorised loop
    rounds the last elements of a tensor differently, so results then depend
    on the group size.
    """

    def __init__(self, params, lr, betas=(0.9, 0.999), eps=1e-8, fused=False):
        self.lr, self.betas, self.eps = lr, betas, eps
        self.m = [torch.zeros_like(p) for p in params]
        self.v = [torch.zeros_like(p) for p in params]
        self.t = 0
        self.fused = bool(fused) and hasattr(torch, "_fused_adam_")

    @torch.no_grad()
    def step(self, params, grads):
        b1, b2 = self.betas
        self.t += 1
        if self.fused:
            steps = [torch.tensor(float(self.t))] * len(params)
            torch._fused_adam_(params, list(grads), self.m, self.v, [], steps, lr=self.lr,
                               beta1=b1, beta2=b2, weight_decay=0.0, eps=self.eps,
                               amsgrad=False, maximize=False)
            return
        bias1 = 1 - b1**self.t
        bias2_sqrt = math.sqrt(1 - b2**self.t)
        torch._foreach_lerp_(self.m, list(grads), 1 - b1)
        torch._foreach_mul_(self.v, b2)
        torch._foreach_addcmul_(self.v, list(grads), list(grads), value=1 - b2)
        denom = torch._foreach_sqrt(self.v)
        torch._foreach_div_(denom, bias2_sqrt)
        torch._foreach_add_(denom, self.eps)
        torch._foreach_addcdiv_(params, self.m, denom, value=-self.lr / bias1)

    def keep(self, index, splits):
        self.m = [m[s(index)] for m, s in zip(self.m, splits)]
        self.v = [v[s(index)] for v, s in zip(self.v, splits)]
