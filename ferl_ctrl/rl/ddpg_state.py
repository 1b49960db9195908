"""Checkpoint state of :class:`ferl_ctrl.rl.LockstepDDPG`, and progress read from it.

Kept apart from :mod:`ferl_ctrl.rl.ddpg` so that the trainer reads top to bottom like a
plain DDPG: :class:`LockstepState` (a base class of the trainer) writes and restores
everything a run needs to continue bit-identically, and checks a checkpoint against the
trainer before restoring anything; :func:`progress_of` reads how far a run is from the
JSON header of its checkpoint, as ``ferl status`` does.
"""

import json

import numpy as np
import torch

from ..exceptions import FerlValueError

__all__ = ["LockstepState", "progress_of", "TIMELINE", "TIMING"]

TIMING = ("acting", "env_steps", "buffer", "updates", "validation", "checkpoints")
"""Phases of ``LockstepDDPG.timing`` (seconds): the actor's exploratory actions, the
plants' steps, writing the replay buffers, the gradient updates, the greedy validation
rollouts and the checkpoint writes."""

TIMELINE = 20
"""Checkpoints whose ``(wall_time, steps)`` a checkpoint keeps, for the recent training rate."""


def progress_of(meta):
    """How far a lock-step run is, from the JSON text of its checkpoint.

    Parameters
    ----------
    meta : str or dict
        The JSON text of :meth:`ferl_ctrl.rl.ddpg_state.LockstepState.state_dict` (e.g.
        :func:`ferl_ctrl.rl.checkpoint.read_meta` of a checkpoint file).

    Returns
    -------
    dict
        ``agents``, ``seeds``, ``env_steps`` (per agent), ``total_steps`` (the
        budget of each agent), ``active`` (agents still training),
        ``success`` (100 % on the evaluation plants at some evaluation),
        ``best_fraction`` (per agent, of its kept snapshot; ``None`` before
        the first evaluation), ``wall_time`` (seconds trained, over every
        resume), ``steps_per_second`` (lock-step env steps per second of
        ``wall_time``), ``remaining_seconds`` (at that rate; 0 when done),
        ``done`` and, when the checkpoint holds the evaluation history,
        ``curve``: per agent ``evaluations`` (how many), ``best_first_steps``
        (its env steps at the first evaluation that reached its best
        validation fraction) and ``late_mean_fraction`` (the mean fraction over
        the second half of its evaluations: how well the training holds what
        it found), and when it records them ``timing``: seconds per phase
        (:data:`TIMING`).

    Raises
    ------
    FerlValueError
        ``meta`` is not the JSON of a lock-step DDPG checkpoint.

    Examples
    --------
    >>> meta = {"K": 1, "steps": 400, "episodes": 2, "active": [0], "env_steps": [400],
    ...         "success": [False], "best_fraction": [0.5], "wall_time": 2.0,
    ...         "seeds": [7], "config": {"total_steps": 1000}}
    >>> p = progress_of(meta)
    >>> p["steps_per_second"], p["remaining_seconds"], p["done"]
    (200.0, 3.0, False)
    >>> meta["history"] = [[[100, -50.0, 0.25], [200, -40.0, 0.5], [300, -45.0, 0.0],
    ...                     [400, -42.0, 0.5]]]
    >>> progress_of(meta)["curve"]
    [{'evaluations': 4, 'best_first_steps': 200, 'late_mean_fraction': 0.25}]
    """
    try:
        if isinstance(meta, str):
            meta = json.loads(meta)
        steps, episodes = int(meta["steps"]), int(meta["episodes"])
        total = int(meta["config"]["total_steps"])
        active = list(meta["active"])
        wall = float(meta["wall_time"])
        info = {
            "agents": int(meta["K"]), "seeds": [int(s) for s in meta["seeds"]],
            "env_steps": [int(n) for n in meta["env_steps"]], "total_steps": total,
            "active": len(active), "success": [bool(b) for b in meta["success"]],
            "best_fraction": [None if f < 0 else float(f) for f in meta["best_fraction"]],
            "wall_time": wall,
        }
    except (ValueError, TypeError, KeyError, AttributeError) as err:
        raise FerlValueError(f"not the JSON of a lock-step DDPG checkpoint ({err!r}); it needs "
                             "K, steps, episodes, active, env_steps, success, best_fraction, "
                             "wall_time, seeds and config.total_steps") from None
    episode = steps // episodes if episodes else 0
    done = not active or (episode > 0 and steps + episode > total)
    rate = steps / wall if wall > 0 else None
    line = meta.get("timeline") or []
    if len(line) >= 2 and line[-1][0] > line[0][0]:       # the recent checkpoints' rate
        rate = (line[-1][1] - line[0][1]) / (line[-1][0] - line[0][0])
    info["steps_per_second"] = rate
    info["remaining_seconds"] = 0.0 if done else (
        None if not rate else max(total - steps, 0) / rate)
    info["done"] = bool(done)
    if meta.get("history") is not None:
        info["curve"] = [_curve(h) for h in meta["history"]]
    if meta.get("timing"):
        info["timing"] = {k: float(v) for k, v in meta["timing"].items()}
    return info


def _curve(history):
    """Summary of one agent's ``(env_steps, greedy_return, fraction)`` evaluations."""
    if not history:
        return {"evaluations": 0, "best_first_steps": None, "late_mean_fraction": None}
    frac = np.array([float(e[2]) for e in history])
    best = frac.max()
    first = next(int(e[0]) for e, f in zip(history, frac) if f == best)
    return {"evaluations": len(history), "best_first_steps": first,
            "late_mean_fraction": float(frac[len(frac) // 2:].mean())}


class LockstepState:
    """Checkpoint state of a lock-step trainer (the base of :class:`~ferl_ctrl.rl.LockstepDDPG`).

    Examples
    --------
    >>> from ferl_ctrl.models import pendulum
    >>> from ferl_ctrl.rl import DDPGConfig, LockstepDDPG
    >>> task = pendulum.swingup_task(steps=20, success_time=0.5)
    >>> cfg = DDPGConfig(total_steps=40, learning_starts=20, batch_size=8)
    >>> tr = LockstepDDPG(task, [[7.0, 1.0]], seeds=[0], config=cfg)
    >>> tr.train_episode()
    >>> again = LockstepDDPG(task, [[7.0, 1.0]], seeds=[0], config=cfg)
    >>> again.load_state_dict(tr.state_dict())
    >>> again.steps, again.episodes
    (20, 1)
    """

    def _check_state(self, tensors, meta):
        """Counters and shapes of a checkpoint must fit this trainer (typed errors)."""
        K, T = self.K, self.task.steps

        def bad(what, value, accepted):
            raise FerlValueError(f"checkpoint {what} is {value!r}; accepted: {accepted}")

        if not isinstance(meta, dict):
            bad("metadata", type(meta).__name__, "a JSON object")
        if meta["K"] != K:
            bad("agent count K", meta["K"], K)
        steps, episodes = meta["steps"], meta["episodes"]
        for name, v in (("steps", steps), ("episodes", episodes), ("updates", meta["updates"]),
                        ("actor_t", meta["actor_t"]), ("critic_t", meta["critic_t"])):
            if not isinstance(v, int) or isinstance(v, bool) or v < 0:
                bad(name, v, "an int >= 0")
        if steps > self.cfg.total_steps or steps != episodes * T:
            bad("steps", steps, f"episodes x {T} = {episodes * T} and <= total_steps "
                                f"{self.cfg.total_steps}")
        active = meta["active"]
        if not isinstance(active, list) or any(not isinstance(a, int) for a in active) or \
                sorted(set(active)) != active or (active and not 0 <= active[0] <= active[-1] < K):
            bad("active agent list", active, f"sorted distinct indices in [0, {K})")
        for name in ("env_steps", "success", "steps_to_success", "best_return", "best_fraction",
                     "has_best", "streak", "rngs", "history", "plant_success", "plant_offset"):
            if len(meta[name]) != K:
                bad(f"{name} length", len(meta[name]), K)
        if any(not 0 <= e <= steps for e in meta["env_steps"]):
            bad("env_steps", meta["env_steps"], f"values in [0, steps={steps}]")
        if any(not 0.0 <= f <= 1.0 for f in meta["best_fraction"] if f != -1.0):
            bad("best_fraction", meta["best_fraction"], "shares in [0, 1] (or -1: none yet)")
        if not 0 < meta["sigma"] <= self.cfg.noise_sigma + 1e-12 and self.cfg.noise_sigma > 0:
            bad("noise sigma", meta["sigma"], f"in (0, {self.cfg.noise_sigma}]")
        need = [n for n in self._required_tensors() if n not in tensors] + [
            f"best{k}.{n}" for k, has in enumerate(meta["has_best"]) if has
            for n in self.actor_names if f"best{k}.{n}" not in tensors]
        if need:
            bad("tensor set", f"missing {need[:5]}", "every tensor the trainer saves")
        Ka = len(active)
        for group, d in (("p", self.p), ("target", self.target)):
            for n, t in d.items():
                lead = Ka * self.C if n.startswith("critic") and self.C > 1 else Ka
                want = (lead, *t.shape[1:])
                got = tuple(tensors[f"{group}.{n}"].shape)
                if got != want:
                    bad(f"tensor {group}.{n} shape", got, want)
        for name, names in (("actor_opt", self.actor_names), ("critic_opt", self.critic_names)):
            for i, n in enumerate(names):
                want = tuple(tensors[f"p.{n}"].shape)
                for mv in "mv":
                    got = tuple(tensors[f"{name}.{mv}{i}"].shape)
                    if got != want:
                        bad(f"tensor {name}.{mv}{i} shape", got, want)
        for n, t in self.buf.items():
            got = tuple(tensors[f"buf.{n}"].shape)
            if got != (Ka, *t.shape[1:]):
                bad(f"tensor buf.{n} shape", got, (Ka, *t.shape[1:]))
        if tuple(tensors["env.params"].shape) != (Ka, self.task.plant.n_params):
            bad("tensor env.params shape", tuple(tensors["env.params"].shape),
                (Ka, self.task.plant.n_params))

    def _required_tensors(self):
        """Names of the tensors every checkpoint of this trainer holds (shapes: checked
        against the active agents by :meth:`_check_state`)."""
        names = [f"p.{n}" for n in self.p] + [f"target.{n}" for n in self.target]
        for name, opt in (("actor_opt", self.actor_opt), ("critic_opt", self.critic_opt)):
            names += [f"{name}.{mv}{i}" for i in range(len(opt.m)) for mv in "mv"]
        names += [f"buf.{n}" for n in self.buf] + ["env.params"]
        return dict.fromkeys(names)

    def state_dict(self):
        """Everything needed to continue bit-identically (tensors and JSON text)."""
        tensors = {f"p.{n}": t.detach() for n, t in self.p.items()}
        tensors.update({f"target.{n}": t for n, t in self.target.items()})
        for name, opt in (("actor_opt", self.actor_opt), ("critic_opt", self.critic_opt)):
            for i, (m, v) in enumerate(zip(opt.m, opt.v)):
                tensors[f"{name}.m{i}"], tensors[f"{name}.v{i}"] = m, v
        tensors.update({f"buf.{n}": t for n, t in self.buf.items()})
        tensors["env.params"] = torch.from_numpy(self.env.params)
        best = {}
        for k, w in enumerate(self.best):
            if w is not None:
                best.update({f"best{k}.{n}": torch.from_numpy(v) for n, v in w.items()})
        tensors.update(best)
        meta = {
            "K": self.K, "steps": self.steps, "updates": self.updates,
            "episodes": self.episodes, "sigma": self.sigma, "active": self.active.tolist(),
            "actor_t": self.actor_opt.t, "critic_t": self.critic_opt.t,
            "env_steps": self.env_steps.tolist(), "success": self.success.tolist(),
            "steps_to_success": self.steps_to_success.tolist(),
            "best_return": [float(b) for b in self.best_return],
            "best_fraction": [float(b) for b in self.best_fraction],
            "plant_success": self.plant_success.tolist(),
            "plant_offset": [[float(o) for o in row] for row in self.plant_offset],
            "streak": self.streak.tolist(), "since_best": self.since_best.tolist(),
            "kept_steps": self.kept_steps.tolist(), "timing": self.timing,
            "has_best": [w is not None for w in self.best], "history": self.history,
            "rngs": [r.bit_generator.state for r in self.rngs], "wall_time": self.wall_time,
            "timeline": [list(e) for e in self.timeline],
            "config": self.cfg.to_dict(), "seeds": self.seeds.tolist(),
        }
        return tensors, json.dumps(meta)

    def load_state_dict(self, state):
        """Restore a :meth:`state_dict` (same task, seeds and config).

        The counters, index lists and tensor shapes are checked against this
        trainer before anything is restored; a mismatch is a
        :class:`~ferl_ctrl.FerlValueError` and leaves the trainer unchanged.
        """
        tensors, meta = state
        try:
            meta = json.loads(meta) if isinstance(meta, str) else meta
            self._check_state(tensors, meta)
        except (KeyError, TypeError, ValueError, IndexError) as err:
            if isinstance(err, FerlValueError):
                raise
            raise FerlValueError(f"checkpoint state is malformed ({type(err).__name__}: "
                                 f"{err})") from None
        free = ("threads", "checkpoint_every")          # may change between runs

        defaults = type(self.cfg)().to_dict()

        def same(saved, ours):
            # an option added after the checkpoint was written matches at its default
            return all(saved.get(k, defaults[k]) == v for k, v in ours.items()
                       if k not in free) and set(saved) <= set(ours)

        if meta["seeds"] != self.seeds.tolist() or not same(meta["config"], self.cfg.to_dict()):
            raise FerlValueError(
                "checkpoint was written by a run with other seeds or another config; "
                f"checkpoint seeds {meta['seeds']}, this run {self.seeds.tolist()}"
            )
        self.p = {n: tensors[f"p.{n}"].clone() for n in self.p}
        self._leaves()
        self.target = {n: tensors[f"target.{n}"].clone() for n in self.target}
        for name, opt in (("actor_opt", self.actor_opt), ("critic_opt", self.critic_opt)):
            opt.m = [tensors[f"{name}.m{i}"].clone() for i in range(len(opt.m))]
            opt.v = [tensors[f"{name}.v{i}"].clone() for i in range(len(opt.v))]
        self.actor_opt.t, self.critic_opt.t = meta["actor_t"], meta["critic_t"]
        self.buf = {n: tensors[f"buf.{n}"].clone() for n in self.buf}
        self.active = np.asarray(meta["active"], dtype=np.int64)
        self.env.params = tensors["env.params"].numpy().copy()
        self.env.num_envs = len(self.active)
        self.steps, self.updates = meta["steps"], meta["updates"]
        self.episodes, self.sigma = meta["episodes"], meta["sigma"]
        self.env_steps = np.asarray(meta["env_steps"], dtype=np.int64)
        self.success = np.asarray(meta["success"], dtype=bool)
        self.steps_to_success = np.asarray(meta["steps_to_success"], dtype=np.int64)
        self.best_return = np.asarray(meta["best_return"], dtype=float)
        self.best_fraction = np.asarray(meta["best_fraction"], dtype=float)
        self.plant_success = np.asarray(meta["plant_success"], dtype=bool)
        self.plant_offset = np.asarray(meta["plant_offset"], dtype=float)
        self.streak = np.asarray(meta["streak"], dtype=np.int64)
        # a checkpoint written before the settle rule and the timing existed holds neither:
        # its run had the rule off, and its phases are not known (they start at zero here)
        self.since_best = np.asarray(meta.get("since_best", [0] * self.K), dtype=np.int64)
        self.kept_steps = np.asarray(meta.get("kept_steps", [-1] * self.K), dtype=np.int64)
        self.timing = {k: float((meta.get("timing") or {}).get(k, 0.0)) for k in TIMING}
        self.best = [
            {n: tensors[f"best{k}.{n}"].numpy().copy() for n in self.actor_names} if has
            else None for k, has in enumerate(meta["has_best"])
        ]
        self.history = [[tuple(e) for e in h] for h in meta["history"]]
        for r, s in zip(self.rngs, meta["rngs"]):
            r.bit_generator.state = s
        self.wall_time = meta["wall_time"]
        self.resumed_wall_time = float(meta["wall_time"])
        self.timeline = [tuple(e) for e in meta.get("timeline", [])]   # older checkpoints: none
