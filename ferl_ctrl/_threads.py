"""Torch thread counts chosen per call by the size of the work.

torch's intra-op pool (OpenMP) speeds up large matmuls and slows small ones:
a call of a few microseconds pays for waking and synchronising the workers,
and when another process keeps a core busy, a descheduled worker stalls every
parallel region (measured: the python-control loop of one pendulum 36x
slower with 2 threads than with 1, the 1600-plant rollout 4x).
:func:`torch_threads` runs one call

* with **one thread** when the work is below :data:`SMALL_FLOPS`;
* otherwise with the **configured count** (``torch.get_num_threads()``
  outside the call, i.e. the user's setting) or one thread, whichever was
  measured faster for this kind of call (``key``): calls are timed from the
  start of one to the start of the next (so time lost to workers spinning
  after a region counts), the loser is re-tried after a back-off of 8, 16,
  ..., 128 calls (so a change of load is noticed and a losing probe costs
  at most 1/128 of the calls).

The count in force before the call is restored on exit.  The count is a
process-wide torch setting: calls made concurrently from several Python
threads may see each other's choice (never a wrong result, only a slower
or faster call); processes (the executors, Ray) each have their own.  Results do not
depend on the count for the batched float32 matmuls used here (torch splits
``bmm`` over the batch and ``mm`` over rows, never a reduction).
"""

import time
from contextlib import contextmanager

import torch

__all__ = ["SMALL_FLOPS", "torch_threads"]

SMALL_FLOPS = 2e7
"""Work (floating-point operations) below which a call runs on one thread."""

_MAX_BACKOFF = 128
_GAP = 20.0           # a period longer than this many call durations is not a loop period


class _Choice:
    """Timing record of one kind of call: seconds per call for 1 and n threads."""

    __slots__ = ("cost", "best", "probe_in", "backoff", "last")

    def __init__(self):
        self.cost = {}            # threads -> smoothed seconds per call
        self.best = None
        self.probe_in = 0
        self.backoff = 8
        self.last = None          # (threads, start, duration) of the previous call


_CHOICES = {}


def _pick(rec, n):
    """Thread count for the next call of ``rec`` (configured count ``n``)."""
    for cand in (n, 1):                        # measure both first
        if cand not in rec.cost:
            return cand
    if rec.probe_in > 0:
        rec.probe_in -= 1
        return rec.best
    return 1 if rec.best == n else n


def _record(rec, threads, seconds):
    """Account one call of ``threads`` threads that took ``seconds``."""
    if threads == rec.best and len(rec.cost) == 2:
        rec.cost[threads] = 0.5 * (rec.cost[threads] + seconds)    # exploiting: smooth
        return
    rec.cost[threads] = seconds                 # first measurement or a probe: fresh
    if len(rec.cost) < 2:
        rec.best = threads
        return
    best = min(rec.cost, key=rec.cost.get)
    rec.backoff = min(2 * rec.backoff, _MAX_BACKOFF) if best == rec.best else 8
    rec.best = best
    rec.probe_in = rec.backoff


@contextmanager
def torch_threads(flops, key=None):
    """Run the body with a thread count suited to ``flops`` of work.

    Parameters
    ----------
    flops : float
        Floating-point operations of the call (an estimate).
    key : hashable, optional
        Kind of call (e.g. the layer shapes and the batch size); calls with
        one key share their timings.  None: no adaptation (the configured
        count above :data:`SMALL_FLOPS`).

    Examples
    --------
    >>> import torch
    >>> from ferl_ctrl._threads import torch_threads
    >>> n = torch.get_num_threads()
    >>> with torch_threads(1e3):
    ...     torch.get_num_threads()
    1
    >>> torch.get_num_threads() == n
    True
    """
    n = torch.get_num_threads()
    if n == 1:
        yield
        return
    if flops < SMALL_FLOPS:
        torch.set_num_threads(1)
        try:
            yield
        finally:
            torch.set_num_threads(n)
        return
    if key is None:
        yield
        return
    rec = _CHOICES.get((key, n))
    if rec is None:
        if len(_CHOICES) > 256:
            _CHOICES.clear()
        rec = _CHOICES[(key, n)] = _Choice()
    start = time.perf_counter()
    if rec.last is not None:                   # close the previous call's period
        th, t0, dur = rec.last
        period = start - t0
        _record(rec, th, period if period < _GAP * dur else dur)
    threads = _pick(rec, n)
    if threads != n:
        torch.set_num_threads(threads)
    try:
        yield
    finally:
        if threads != n:
            torch.set_num_threads(n)
        rec.last = (threads, start, time.perf_counter() - start)
