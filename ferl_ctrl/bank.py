"""The batched bank: K policies evaluated on N states in one call.

:class:`PolicyBank` groups its policies by architecture: same-shape MLPs run as
one :class:`~ferl_ctrl.mlp.MLPStack` (batched matmuls in float32, bfloat16 or exact
float64), linear policies with the same observation as one stacked gain, any
other policy on its own.  Persistence is data only (``ferl_ctrl._policy_io``):
weights in safetensors, everything else in JSON, so loading never runs code.
"""

import numpy as np

from ._policy_io import load_bank, save_bank
from .checks import _box_text, batch, choice
from .exceptions import FerlArgument, FerlDimension, FerlValueError
from .mlp import MLPStack
from .observations import observe
from .policy import LinearPolicy, MLPPolicy, Policy

__all__ = ["PolicyBank", "PRECISIONS"]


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
                impl = MLPStack(pols)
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
            (:class:`~ferl_ctrl.CallablePolicy`).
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
