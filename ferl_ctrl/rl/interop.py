"""Interoperability: Stable-Baselines3 actors, TorchScript and ONNX.

* :func:`policy_from_sb3` turns the deterministic actor of a
  Stable-Baselines3 DDPG, TD3 or SAC model into an :class:`ferl_ctrl.MLPPolicy`
  (extra ``sb3``);
* :func:`to_torchscript` / :func:`from_torchscript` write and read an
  MLPPolicy as a TorchScript module (observation -> action, ``u_max``
  included), its observation name and activations in the archive's
  ``extra_files``;
* :func:`to_onnx` / :func:`from_onnx` do the same with ONNX (extra ``onnx``:
  ``onnx`` and ``onnxruntime``), the metadata in the model's
  ``metadata_props``.

The exported graph maps the *observation* (e.g. ``[cos θ, sin θ, θ̇]``) to the
physical action; the observation function itself stays a name, as in saved
banks.

Examples
--------
>>> import io, numpy as np
>>> import ferl_ctrl as fc
>>> pol = fc.MLPPolicy([np.ones((4, 3)) * 0.1, np.ones((1, 4))], [np.zeros(4), np.zeros(1)],
...                    u_max=30.0)
>>> buf = io.BytesIO()
>>> to_torchscript(pol, buf)
>>> _ = buf.seek(0)
>>> again = from_torchscript(buf)
>>> x = np.array([[0.5, 0.1]])
>>> bool(np.allclose(again(x), pol(x))), again.observation
(True, 'pendulum_cos_sin')
"""

import json
import warnings

import numpy as np
import torch

from ..exceptions import FerlArgument, require
from ..policy import MLPPolicy

__all__ = ["policy_from_sb3", "to_torchscript", "from_torchscript", "to_onnx", "from_onnx"]

_ACT = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh, "identity": torch.nn.Identity}


def _linears(seq):
    layers = [m for m in seq if isinstance(m, torch.nn.Linear)]
    return [m.weight.detach().numpy().copy() for m in layers], \
        [m.bias.detach().numpy().copy() for m in layers]


def policy_from_sb3(model, u_max=None, observation="pendulum_cos_sin", metadata=None):
    """Convert a Stable-Baselines3 DDPG/TD3/SAC actor to an MLPPolicy.

    Parameters
    ----------
    model : stable_baselines3.DDPG, TD3 or SAC
        Trained on an environment whose observation is ``observation`` of the
        plant state (e.g. :class:`ferl_ctrl.rl.PlantEnv`).
    u_max : float or array_like, optional
        Physical action at normalised action 1.  By default the upper bound of
        the model's action space (SB3 squashes to [-1, 1] and rescales to the
        box, which must be symmetric).
    observation : str, optional
    metadata : dict, optional

    Returns
    -------
    ferl_ctrl.MLPPolicy
        Same actions as ``model.predict(obs, deterministic=True)`` (scaled).
    """
    require("stable_baselines3", "sb3")
    space = model.action_space
    low, high = np.asarray(space.low, float), np.asarray(space.high, float)
    if not np.allclose(low, -high):
        raise FerlArgument(f"the action space must be symmetric, got [{low}, {high}]")
    scale = high if u_max is None else np.broadcast_to(np.asarray(u_max, float), high.shape)
    actor = model.actor
    if hasattr(actor, "mu") and isinstance(actor.mu, torch.nn.Sequential):   # DDPG / TD3
        Ws, bs = _linears(actor.mu)
        acts = [type(m) for m in actor.mu if not isinstance(m, torch.nn.Linear)]
    elif hasattr(actor, "latent_pi") and hasattr(actor, "mu"):                # SAC
        Ws, bs = _linears(actor.latent_pi)
        W, b = _linears([actor.mu])
        Ws, bs = Ws + W, bs + b
        acts = [type(m) for m in actor.latent_pi if not isinstance(m, torch.nn.Linear)]
        acts.append(torch.nn.Tanh)
        if getattr(actor, "use_sde", False):
            raise FerlArgument("SAC with gSDE is not supported")
    else:
        raise FerlArgument(f"unsupported SB3 actor {type(actor).__name__}")
    hidden = {a for a in acts[:-1]}
    names = {torch.nn.ReLU: "relu", torch.nn.Tanh: "tanh"}
    if len(hidden) > 1 or acts[-1] is not torch.nn.Tanh or not hidden <= set(names):
        raise FerlArgument(f"unsupported activation pattern {[a.__name__ for a in acts]}")
    meta = {"source": f"stable_baselines3.{type(model).__name__}", **(metadata or {})}
    return MLPPolicy(Ws, bs, hidden_activation=names[hidden.pop()] if hidden else "relu",
                     output_activation="tanh", u_max=scale, observation=observation,
                     metadata=meta)


class _Scaled(torch.nn.Module):
    def __init__(self, net, u_max, tanh):
        super().__init__()
        self.net = net
        self.register_buffer("u_max", torch.as_tensor(u_max, dtype=torch.float32))
        self.tanh = tanh

    def forward(self, obs):
        z = self.net(obs)
        if self.tanh:
            return self.u_max * torch.tanh(z)
        return torch.maximum(torch.minimum(z, self.u_max), -self.u_max)


def _module(policy):
    if not isinstance(policy, MLPPolicy):
        raise FerlArgument(f"policy must be an MLPPolicy, got {type(policy).__name__}")
    layers = []
    n = len(policy.weights)
    for i, (W, b) in enumerate(zip(policy.weights, policy.biases)):
        lin = torch.nn.Linear(W.shape[1], W.shape[0])
        with torch.no_grad():
            lin.weight.copy_(W)
            lin.bias.copy_(b)
        layers.append(lin)
        if i < n - 1:
            layers.append(_ACT[policy.hidden_activation]())
    u_max = policy.u_max if policy.u_max is not None else np.full(policy.n_act, np.inf)
    return _Scaled(torch.nn.Sequential(*layers), u_max,
                   policy.output_activation == "tanh").eval()


def _meta(policy):
    return json.dumps({"observation": policy.observation,
                       "hidden_activation": policy.hidden_activation,
                       "output_activation": policy.output_activation,
                       "u_max": None if policy.u_max is None else policy.u_max.tolist(),
                       "metadata": policy.metadata})


def _from_meta(Ws, bs, meta):
    meta = json.loads(meta)
    return MLPPolicy(Ws, bs, hidden_activation=meta["hidden_activation"],
                     output_activation=meta["output_activation"], u_max=meta["u_max"],
                     observation=meta["observation"], metadata=meta["metadata"])


def to_torchscript(policy, f):
    """Write an MLPPolicy as TorchScript to path or file object ``f``."""
    with warnings.catch_warnings():   # torch >= 2.10 deprecates TorchScript; it still works
        warnings.simplefilter("ignore", DeprecationWarning)
        scripted = torch.jit.script(_module(policy))
        torch.jit.save(scripted, f, _extra_files={"ferl_policy.json": _meta(policy)})


def from_torchscript(f):
    """Read an MLPPolicy written by :func:`to_torchscript`."""
    extra = {"ferl_policy.json": ""}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        mod = torch.jit.load(f, map_location="cpu", _extra_files=extra)
    if not extra["ferl_policy.json"]:
        raise FerlArgument("not a ferl_ctrl TorchScript policy (no ferl_policy.json inside)")
    sd = mod.state_dict()
    keys = sorted({k.rsplit(".", 1)[0] for k in sd if k.startswith("net.")},
                  key=lambda k: int(k.split(".")[1]))
    Ws = [sd[f"{k}.weight"].numpy() for k in keys]
    bs = [sd[f"{k}.bias"].numpy() for k in keys]
    return _from_meta(Ws, bs, extra["ferl_policy.json"])


def to_onnx(policy, path):
    """Write an MLPPolicy as an ONNX model (extra ``onnx``)."""
    onnx = require("onnx", "onnx")
    mod = _module(policy)
    dummy = torch.zeros(1, policy.obs_dim)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(mod, (dummy,), str(path), input_names=["obs"], output_names=["u"],
                          dynamic_axes={"obs": {0: "N"}, "u": {0: "N"}}, dynamo=False)
    model = onnx.load(str(path))
    entry = model.metadata_props.add()
    entry.key, entry.value = "ferl_policy", _meta(policy)
    onnx.save(model, str(path))


def from_onnx(path):
    """Read an MLPPolicy written by :func:`to_onnx` (extra ``onnx``)."""
    onnx = require("onnx", "onnx")
    from onnx import numpy_helper

    model = onnx.load(str(path))
    meta = {p.key: p.value for p in model.metadata_props}.get("ferl_policy")
    if meta is None:
        raise FerlArgument(f"{path} is not a ferl_ctrl ONNX policy (no ferl_policy metadata)")
    init = {t.name: numpy_helper.to_array(t) for t in model.graph.initializer}
    keys = sorted({k.rsplit(".", 1)[0] for k in init if k.startswith("net.")},
                  key=lambda k: int(k.split(".")[1]))
    Ws = [init[f"{k}.weight"] for k in keys]
    bs = [init[f"{k}.bias"] for k in keys]
    return _from_meta(Ws, bs, meta)
