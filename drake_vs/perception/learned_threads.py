"""The CPU threads PyTorch gives the learned features (process-wide).

PyTorch has one intra-op thread pool per process: ``torch.set_num_threads(n)`` sets it for
every network the process runs, and it stays so.  The learned features set it where their
networks run -- :class:`~drake_vs.perception.learned_embedding.LearnedEmbedding` and
:class:`~drake_vs.perception.learned_pose.LearnedPose` before each inference (when torch is
not at their count already: one ``torch.get_num_threads()`` a frame otherwise), and
:func:`~drake_vs.perception.learned_training.train` before training -- so a run or a
training uses the count it was given whatever ran before it in the process, and torch is
left at that count afterwards (nothing here restores an earlier count: a host program that
wants its own sets it again).

Defaults (measured: benchmarks/RESULTS.md, "Learned features: CPU threads"):

- :data:`INFERENCE_THREADS` = 1 (the scenario keys ``servo.scheme.subspace.threads`` of
  ``!Learned`` and ``servo.scheme.threads`` of ``!LearnedPose``): a frame's network is a few
  ms of small convolutions, which a second thread barely shortens on an idle machine, while
  on a busy one a parallel region waits at every layer for the thread another process has
  pre-empted (issue 22: ``learned_feature_plane`` 121 s, 210 ms a frame with two threads
  against 9.6 s, 8.7 ms with one).
- :data:`TRAINING_THREADS` = 1 (``drake-vs train --threads N``), for the same reason; on an
  idle machine ``--threads 2`` trains faster (the figures in RESULTS.md).  The weights of a
  training depend on its thread count in the last bits of float32 (same seed, same data,
  same count: the same weights).

Inter-op threads (``torch.set_num_interop_threads``) are not set: these networks run no
inter-op work, so that pool is never started (tested), and torch lets a process set it once
only, before any parallel work -- a choice left to the program that embeds drake_vs.

Campaigns: :func:`at_most` caps the count of every learned network run inside it (a dask
worker runs its batch under ``at_most(1)``: as many workers as cores, one thread each,
whatever the scenario's key asks); :func:`effective` is the count a network would use.
"""
from __future__ import annotations

import contextlib
import contextvars

#: torch's intra-op threads for a network run in the loop (the scenario keys' default)
INFERENCE_THREADS = 1
#: torch's intra-op threads for ``drake-vs train`` (``--threads``' default)
TRAINING_THREADS = 1
#: the range of every thread count (the scenario keys, --threads, TrainingConfig.threads)
MAX_THREADS = 256

_CAP: contextvars.ContextVar[int | None] = contextvars.ContextVar("drake_vs_learned_threads_cap", default=None)


@contextlib.contextmanager
def at_most(n: int):
    """Within: every learned network uses at most ``n`` threads (this thread's context)."""
    token = _CAP.set(int(n))
    try:
        yield
    finally:
        _CAP.reset(token)


def checked(n: int | None) -> int | None:
    """``n`` if it is None or a whole number in [1, :data:`MAX_THREADS`], else ValueError."""
    if n is not None and (isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_THREADS):
        raise ValueError(f"threads must be a whole number in [1, {MAX_THREADS}], got {n!r}")
    return n


def effective(n: int) -> int:
    """The thread count a network asking for ``n`` uses here (``n``, or the :func:`at_most` cap)."""
    cap = _CAP.get()
    return int(n) if cap is None else min(int(n), cap)


def use(torch, n: int | None) -> int:
    """Set torch's intra-op threads (process-wide) to :func:`effective` (``n``) if they are
    not that already (``n`` None: torch's count as it is, the cap aside); returns the count."""
    current = torch.get_num_threads()
    n = effective(current if n is None else n)
    if current != n:
        torch.set_num_threads(n)
    return n


__all__ = ["INFERENCE_THREADS", "TRAINING_THREADS", "MAX_THREADS", "at_most", "checked", "effective", "use"]
