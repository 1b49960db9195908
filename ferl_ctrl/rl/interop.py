"""Interoperability: Stable-Baselines3 actors, TorchScript and ONNX.

* :func:`~ferl_ctrl.rl.policy_from_sb3` turns the deterministic actor of a
  Stable-Baselines3 DDPG, TD3 or SAC model into an :class:`ferl_ctrl.MLPPolicy`
  (extra ``sb3``);
* :func:`~ferl_ctrl.rl.to_torchscript` / :func:`~ferl_ctrl.rl.from_torchscript` write and read an
  MLPPolicy as a TorchScript module (observation -> action, ``u_max``
  included), its observation name and activations in the archive's
  ``extra_files``;
* :func:`~ferl_ctrl.rl.to_onnx` / :func:`~ferl_ctrl.rl.from_onnx` do the same with ONNX
  (extra ``onnx``: ``onnx`` and ``onnxruntime``), the metadata in the model's
  ``metadata_props``;
* :func:`~ferl_ctrl.rl.convert_to_bank` imports any of these files once and saves the
  policy in the bank format (safetensors + JSON), which loads without trust.

**Which files are code.**  A TorchScript archive and a Stable-Baselines3
``.zip`` are *code*: ``torch.jit.load`` runs TorchScript stored in the file
(e.g. a ``__setstate__``), and SB3's loader unpickles objects.  Their readers
refuse with :class:`ferl_ctrl.FerlValueError` unless called with
``trusted=True`` (keyword-only) — pass it only for files you made or whose
source you trust, then convert them to a bank.  ONNX is data (protobuf,
parsed without running anything; external-data references are refused), and
so are banks, pretrained folders and training checkpoints (safetensors +
JSON).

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
>>> again = from_torchscript(buf, trusted=True)     # our own file: trusted
>>> x = np.array([[0.5, 0.1]])
>>> bool(np.allclose(again(x), pol(x))), again.observation
(True, 'pendulum_cos_sin')
"""

import json
import os
import warnings

import numpy as np
import torch

from ..bank import PolicyBank
from ..exceptions import FerlArgument, FerlError, FerlValueError, require
from ..policy import MLPPolicy

__all__ = ["policy_from_sb3", "to_torchscript", "from_torchscript", "to_onnx", "from_onnx",
           "convert_to_bank"]

_ACT = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh, "identity": torch.nn.Identity}
_SB3_ALGOS = ("DDPG", "TD3", "SAC")


def _name(f):
    if isinstance(f, (str, os.PathLike)):
        return repr(os.fspath(f))
    return f"<{type(f).__name__}>"


def _refuse(kind, func, f, why):
    raise FerlValueError(
        f"{func} refuses to load {_name(f)}: a {kind} file is code ({why}), so loading it "
        f"could run anything it contains.  If you made this file or trust its source, call "
        f"{func}(..., trusted=True); then save the policy in the safe bank format, e.g. "
        f"fc.rl.interop.convert_to_bank(path, out_dir, trusted=True) or "
        f"fc.PolicyBank([policy]).save(out_dir), which loads without trust"
    )


def _trusted(trusted):
    if not isinstance(trusted, bool):
        raise FerlArgument(f"trusted must be True or False, got {trusted!r}")
    return trusted


def _linears(seq):
    layers = [m for m in seq if isinstance(m, torch.nn.Linear)]
    return [m.weight.detach().numpy().copy() for m in layers], \
        [m.bias.detach().numpy().copy() for m in layers]


def policy_from_sb3(model, u_max=None, observation="pendulum_cos_sin", metadata=None, *,
                    trusted=False, algo=None):
    """Convert a Stable-Baselines3 DDPG/TD3/SAC actor to an MLPPolicy.

    Parameters
    ----------
    model : stable_baselines3.DDPG, TD3 or SAC, or str / os.PathLike
        Trained on an environment whose observation is ``observation`` of the
        plant state (e.g. :class:`ferl_ctrl.rl.PlantEnv`).  A path to an SB3
        ``.zip`` is loaded with SB3's own loader, which unpickles code: it
        needs ``trusted=True`` and ``algo``.  An in-memory model is converted
        without loading anything.
    u_max : float or array_like, optional
        Physical action at normalised action 1.  By default the upper bound of
        the model's action space (SB3 squashes to [-1, 1] and rescales to the
        box, which must be symmetric).
    observation : str, optional
    metadata : dict, optional
    trusted : bool, optional, keyword-only
        Required (True) to load a model from a file; see the module notes.
    algo : {"DDPG", "TD3", "SAC"}, optional, keyword-only
        The algorithm class that saved the file (with a path only).

    Returns
    -------
    ferl_ctrl.MLPPolicy
        Same actions as ``model.predict(obs, deterministic=True)`` (scaled).

    Raises
    ------
    FerlValueError
        A path without ``trusted=True`` (nothing is read), or a file SB3
        cannot load.

    Examples
    --------
    With the ``sb3`` extra (``pip install "ferl_ctrl[sb3]"``):

    >>> import numpy as np
    >>> from stable_baselines3 import TD3                         # doctest: +SKIP
    >>> from ferl_ctrl.models import pendulum
    >>> from ferl_ctrl.rl import PlantEnv
    >>> env = PlantEnv(pendulum.swingup_task(u_max=50.0), params={"l": 7.0, "m": 1.0})
    >>> model = TD3("MlpPolicy", env, seed=0).learn(2_000)        # doctest: +SKIP
    >>> pol = policy_from_sb3(model, observation="pendulum_cos_sin")  # doctest: +SKIP
    >>> pol(np.array([[np.pi, 0.0]])).shape                       # doctest: +SKIP
    (1, 1)
    """
    if isinstance(model, (str, bytes, os.PathLike)):
        if not _trusted(trusted):
            _refuse("Stable-Baselines3 .zip", "policy_from_sb3", model,
                    "SB3's loader unpickles the objects stored in it")
        if algo not in _SB3_ALGOS:
            raise FerlArgument(f"policy_from_sb3 of a file needs algo, one of {_SB3_ALGOS}, "
                               f"got {algo!r}")
        sb3 = require("stable_baselines3", "sb3")
        try:
            model = getattr(sb3, algo).load(os.fspath(model), device="cpu")
        except (OSError, ValueError, KeyError, RuntimeError, EOFError) as err:
            raise FerlValueError(f"{_name(model)}: not a Stable-Baselines3 {algo} file "
                                 f"({type(err).__name__}: {err})") from None
    _trusted(trusted)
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


def _from_meta(Ws, bs, meta, where):
    from .._policy_io import parse_json

    meta = parse_json(meta.encode("utf-8") if isinstance(meta, str) else meta, where)
    keys = ("observation", "hidden_activation", "output_activation", "u_max", "metadata")
    if not isinstance(meta, dict) or any(k not in meta for k in keys):
        raise FerlValueError(f"{where}: the ferl_policy metadata must be an object with keys "
                             f"{list(keys)}, got {meta!r:.200}")
    if not Ws:
        raise FerlValueError(f"{where}: no net.<i>.weight layers found")
    try:
        return MLPPolicy(Ws, bs, hidden_activation=meta["hidden_activation"],
                         output_activation=meta["output_activation"], u_max=meta["u_max"],
                         observation=meta["observation"], metadata=meta["metadata"])
    except FerlError as err:
        raise type(err)(f"{where}: {err}") from None


def _layers(arrays, where):
    """Weights and biases of ``net.<i>.weight`` / ``net.<i>.bias`` entries, in order."""
    try:
        keys = sorted({k.rsplit(".", 1)[0] for k in arrays if k.startswith("net.")},
                      key=lambda k: int(k.split(".")[1]))
        Ws = [np.asarray(arrays[f"{k}.weight"]) for k in keys]
        bs = [np.asarray(arrays[f"{k}.bias"]) for k in keys]
    except (KeyError, ValueError, IndexError) as err:
        raise FerlValueError(f"{where}: unexpected layer names ({err}); expected "
                             f"net.<i>.weight and net.<i>.bias") from None
    for a in Ws + bs:
        if a.dtype.kind != "f":
            raise FerlValueError(f"{where}: weights must be floating point, got {a.dtype}")
    return Ws, bs


def to_torchscript(policy, f):
    """Write an MLPPolicy as TorchScript to path or file object ``f``.

    Parameters
    ----------
    policy : ferl_ctrl.MLPPolicy
    f : str, path or binary file object
        Where to write.  TorchScript is code: reading it back needs
        ``from_torchscript(f, trusted=True)``.

    Examples
    --------
    >>> import io, numpy as np, ferl_ctrl as fc
    >>> pol = fc.MLPPolicy([np.ones((4, 3)), np.ones((1, 4))], [np.zeros(4), np.zeros(1)],
    ...                    u_max=2.0, observation="pendulum_cos_sin")
    >>> buf = io.BytesIO()
    >>> to_torchscript(pol, buf)
    >>> _ = buf.seek(0)
    >>> back = from_torchscript(buf, trusted=True)
    >>> x = np.array([[np.pi, 0.0], [0.1, -0.2]])
    >>> np.allclose(back(x), pol(x)), back.observation
    (True, 'pendulum_cos_sin')
    """
    with warnings.catch_warnings():   # torch >= 2.10 deprecates TorchScript; it still works
        warnings.simplefilter("ignore", DeprecationWarning)
        scripted = torch.jit.script(_module(policy))
        torch.jit.save(scripted, f, _extra_files={"ferl_policy.json": _meta(policy)})


def from_torchscript(f, *, trusted=False):
    """Read an MLPPolicy written by :func:`to_torchscript` -- only if trusted.

    A TorchScript file is **code**: ``torch.jit.load`` runs TorchScript
    stored in it (a module's ``__setstate__``, for instance).  Without
    ``trusted=True`` this function refuses before reading a byte.  To keep a
    policy from such a file, load it once with ``trusted=True`` and save it
    as a bank (:func:`convert_to_bank` or :meth:`ferl_ctrl.PolicyBank.save`),
    which is data and loads without trust.

    Parameters
    ----------
    f : str, os.PathLike or binary file object
    trusted : bool, keyword-only
        Set True only for files you made or whose source you trust.

    Returns
    -------
    ferl_ctrl.MLPPolicy

    Raises
    ------
    FerlValueError
        Not trusted (nothing is read), or a corrupt file (the message names it).
    FerlArgument
        A valid TorchScript archive that is not a ferl_ctrl policy.

    Examples
    --------
    Without ``trusted=True`` nothing is read:

    >>> import io
    >>> from_torchscript(io.BytesIO(b"anything"))
    Traceback (most recent call last):
    ...
    ferl_ctrl.exceptions.FerlValueError: from_torchscript refuses to load <BytesIO>: ...
    """
    if not _trusted(trusted):
        _refuse("TorchScript", "from_torchscript", f,
                "torch.jit.load runs TorchScript stored in it, e.g. a __setstate__")
    where = _name(f)
    if isinstance(f, (str, os.PathLike)) and not os.path.isfile(os.fspath(f)):
        raise FerlValueError(f"{where}: no such TorchScript file")
    extra = {"ferl_policy.json": ""}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            mod = torch.jit.load(f, map_location="cpu", _extra_files=extra)
    except (RuntimeError, ValueError, OSError) as err:
        raise FerlValueError(f"{where}: not a TorchScript archive ({str(err)[:200]})") \
            from None
    if not extra["ferl_policy.json"]:
        raise FerlArgument(f"{where}: not a ferl_ctrl TorchScript policy (no "
                           f"ferl_policy.json inside; write one with to_torchscript)")
    sd = {k: v.detach().numpy() for k, v in mod.state_dict().items()}
    Ws, bs = _layers(sd, where)
    return _from_meta(Ws, bs, extra["ferl_policy.json"], where)


def to_onnx(policy, path):
    """Write an MLPPolicy as an ONNX model (extra ``onnx``).

    Parameters
    ----------
    policy : ferl_ctrl.MLPPolicy
    path : str or path
        The ``.onnx`` file written.

    Examples
    --------
    With the ``onnx`` extra (``pip install "ferl_ctrl[onnx]"``):

    >>> import os, tempfile, numpy as np, ferl_ctrl as fc
    >>> pol = fc.MLPPolicy([np.ones((4, 3)), np.ones((1, 4))], [np.zeros(4), np.zeros(1)],
    ...                    u_max=2.0, observation="pendulum_cos_sin")
    >>> path = os.path.join(tempfile.mkdtemp(), "policy.onnx")
    >>> to_onnx(pol, path)                                        # doctest: +SKIP
    >>> back = from_onnx(path)                                    # doctest: +SKIP
    >>> x = np.array([[np.pi, 0.0], [0.1, -0.2]])
    >>> np.allclose(back(x), pol(x))                              # doctest: +SKIP
    True
    """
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


ONNX_CAP = 2**31 - 1
"""Largest ONNX file ``from_onnx`` reads (protobuf's limit on one message)."""


def from_onnx(path):
    """Read an MLPPolicy written by :func:`to_onnx` (extra ``onnx``).

    ONNX is data: the file is parsed as protobuf and only its initializers
    and metadata are read (nothing in it is run, and tensors stored in
    external files are refused), so no ``trusted`` flag is needed.

    Parameters
    ----------
    path : str or path
        A file written by :func:`to_onnx`.

    Returns
    -------
    ferl_ctrl.MLPPolicy

    Raises
    ------
    FerlValueError
        Missing, truncated or corrupt file (the message names it).
    FerlArgument
        A valid ONNX model that is not a ferl_ctrl policy.

    Examples
    --------
    See :func:`to_onnx`; a file that is not ONNX is refused by name:

    >>> import os, tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "junk.onnx")
    >>> with open(path, "wb") as fh:
    ...     _ = fh.write(b"not protobuf")
    >>> from_onnx(path)                                           # doctest: +SKIP
    Traceback (most recent call last):
    ...
    ferl_ctrl.exceptions.FerlValueError: ...junk.onnx...
    """
    onnx = require("onnx", "onnx")
    from onnx import numpy_helper

    where = _name(path)
    if not os.path.isfile(os.fspath(path)):
        raise FerlValueError(f"{where}: no such ONNX file (or not a regular file)")
    size = os.path.getsize(os.fspath(path))
    if size > ONNX_CAP:                 # protobuf cannot parse more; do not read it
        raise FerlValueError(f"{where}: {size} bytes, more than an ONNX model can hold "
                             f"({ONNX_CAP} bytes, protobuf's 2 GiB limit)")
    try:
        # protobuf parsing only; external tensor files are not followed
        model = onnx.load(os.fspath(path), load_external_data=False)
    except Exception as err:     # protobuf DecodeError and friends
        raise FerlValueError(f"{where}: not a valid ONNX model ({str(err)[:200]})") from None
    meta = {p.key: p.value for p in model.metadata_props}.get("ferl_policy")
    if meta is None:
        raise FerlArgument(f"{where} is not a ferl_ctrl ONNX policy (no ferl_policy "
                           f"metadata; write one with to_onnx)")
    init = {}
    for t in model.graph.initializer:
        if t.data_location == onnx.TensorProto.EXTERNAL:
            raise FerlValueError(f"{where}: tensor {t.name!r} refers to external data; "
                                 f"only self-contained ONNX files are read")
        try:
            init[t.name] = numpy_helper.to_array(t)
        except Exception as err:
            raise FerlValueError(f"{where}: tensor {t.name!r} is corrupt ({err})") from None
    Ws, bs = _layers(init, where)
    return _from_meta(Ws, bs, meta, where)


def convert_to_bank(src, out_dir, *, trusted=False, format=None, metadata=None):
    """Import a TorchScript, ONNX or Stable-Baselines3 file once, save it as a bank.

    The bank format (safetensors + JSON) is data: :meth:`ferl_ctrl.PolicyBank.load`
    of ``out_dir`` never runs code, whereas the source may be code.

    Parameters
    ----------
    src : str or os.PathLike
    out_dir : str or os.PathLike
        Bank folder written (atomically) by :meth:`ferl_ctrl.PolicyBank.save`.
    trusted : bool, keyword-only
        Needed for TorchScript and SB3 sources (code); not for ONNX.
    format : {"torchscript", "onnx", "sb3-DDPG", "sb3-TD3", "sb3-SAC"}, optional
        By default from the suffix: ``.pt``/``.ts``/``.jit`` TorchScript,
        ``.onnx`` ONNX; SB3 files need the format.
    metadata : dict, optional
        Bank metadata.

    Returns
    -------
    ferl_ctrl.PolicyBank
        The one-policy bank, as saved.

    Examples
    --------
    >>> import os, tempfile, numpy as np
    >>> import ferl_ctrl as fc
    >>> d = tempfile.mkdtemp()
    >>> pol = fc.MLPPolicy([np.ones((1, 3))], [np.zeros(1)], u_max=2.0)
    >>> to_torchscript(pol, os.path.join(d, "p.pt"))
    >>> bank = convert_to_bank(os.path.join(d, "p.pt"), os.path.join(d, "bank"), trusted=True)
    >>> len(fc.PolicyBank.load(os.path.join(d, "bank")))      # loads without trust
    1
    """
    formats = ("torchscript", "onnx") + tuple(f"sb3-{a}" for a in _SB3_ALGOS)
    if not isinstance(src, (str, os.PathLike)):
        raise FerlArgument(f"src must be a file path, got {type(src).__name__}")
    if format is None:
        ext = os.path.splitext(os.fspath(src))[1].lower()
        format = {".pt": "torchscript", ".ts": "torchscript", ".jit": "torchscript",
                  ".onnx": "onnx"}.get(ext)
        if format is None:
            raise FerlArgument(f"cannot tell the format of {_name(src)} from its suffix; "
                               f"pass format=, one of {formats}")
    if format not in formats:
        raise FerlArgument(f"format must be one of {formats}, got {format!r}")
    if format == "torchscript":
        pol = from_torchscript(src, trusted=trusted)
    elif format == "onnx":
        pol = from_onnx(src)
    else:
        pol = policy_from_sb3(src, trusted=trusted, algo=format[4:])
    bank = PolicyBank([pol])
    bank.save(out_dir, metadata=metadata)
    return bank
