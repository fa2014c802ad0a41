"""The processes of a search: :class:`Workers`.

A search hands its batches of trials (and, on a redundant task, pieces of its IK seeds) out to worker
processes, started once, and does its share of them itself. The robot, path and task reach each worker
once, when it starts (a forked worker inherits them; elsewhere they are pickled once per worker), so a
piece of work carries only its own arguments and results: pickling the robot alone costs about 5 ms each
way. The results' arrays come back through shared memory (:mod:`kinsmooth.transport`). The pieces are cut
before they are handed out, so the results do not depend on the number of jobs; this process is one of
them (with one job, or one piece, the only one).
"""

from __future__ import annotations

import concurrent.futures as cf
import os
import signal
import threading
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

from .errors import OptionError
from .path import Path
from .robot import Robot
from .tasks import Task
from .transport import SharedFolder, discard, pack, shared_folder, unpack

#: Pieces of work per core below which they run in this process by default.
PARALLEL_MIN_PIECES = 1


class Context(NamedTuple):
    """What every piece of work of a search reads: the arm, the path and the task."""

    robot: Robot
    path: Path
    task: Task


_CONTEXT: Context | None = None  # in a worker process: its search's context
_FOLDER: str | None = None  # ... and the folder its results are shared through
#: Threads shutting down pools closed without waiting: joined before the next fork and at exit.
_CLOSING: list[threading.Thread] = []
_JOINED_AT_EXIT = False  # whether _join_closing is registered to run at exit


def _start_worker(robot: Robot, path: Path, task: Task, folder: str | None) -> None:
    global _CONTEXT, _FOLDER
    _CONTEXT, _FOLDER = Context(robot, path, task), folder
    # Ctrl-C is this process's to handle (it stops the workers): a worker stopped half-way through sending a
    # result would leave the pipe unreadable
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _join_closing() -> None:
    """Wait for the pools closed without waiting to be gone (their processes and threads)."""
    while _CLOSING:
        _CLOSING.pop().join()


def _close_later(pool: cf.ProcessPoolExecutor) -> None:
    """Shut ``pool`` down in a thread of its own (its workers exit once their pieces are done) while this
    process goes on. The thread is joined before the next fork (a child forked while a pool's threads run
    could deadlock) and at exit before ``concurrent.futures`` wakes its pools' threads there (on Python <
    3.12.8 that wake-up races a pool still closing and may print an ignored ``OSError``, CPython
    gh-125451). ``shutdown(wait=False)`` would leave nothing to join: the pool forgets its threads."""
    global _JOINED_AT_EXIT
    closing = threading.Thread(target=pool.shutdown, kwargs={"wait": True, "cancel_futures": True},
                               name="kinsmooth-workers-exit")
    closing.start()
    _CLOSING.append(closing)
    if not _JOINED_AT_EXIT:
        # CPython's hooks run before its threads are joined at exit, the last registered first:
        # concurrent.futures registered its wake-up when it made its first pool, before this
        register = getattr(threading, "_register_atexit", None)
        if register is not None:
            register(_join_closing)
        _JOINED_AT_EXIT = True


def _run_piece(fn: Callable[[Context, Any], Any], piece: Any) -> Any:
    return pack(fn(_CONTEXT, piece), _FOLDER)


def default_jobs(pieces: int) -> int:
    """Processes worth using for ``pieces`` independent pieces of work: the cores when there are at least
    :data:`PARALLEL_MIN_PIECES` per core, else 1 (a process costs more than a short piece)."""
    cores = os.cpu_count() or 1
    return min(cores, pieces) if pieces >= PARALLEL_MIN_PIECES * cores else 1


def check_jobs(jobs: int) -> None:
    """Raise :class:`OptionError` unless ``jobs`` (processes, this one included) is a positive integer."""
    if jobs < 1:
        raise OptionError(f"jobs must be a positive integer (number of processes), got {jobs}")


class Ahead(NamedTuple):
    """A piece of :meth:`Workers.ahead` on its way: ``result()`` waits for it."""

    future: cf.Future

    def result(self) -> Any:
        return unpack(self.future.result())


class Workers:
    """The worker processes of one search (a context manager; started when first needed).

    Args:
        robot, path, task: the context every piece of work reads.
        jobs: processes working at once, this one included; ``None``: :func:`default_jobs` of each call's
            pieces.
    """

    def __init__(self, robot: Robot, path: Path, task: Task, jobs: int | None = None):
        if jobs is not None:
            check_jobs(jobs)
        self.context, self.jobs = Context(robot, path, task), jobs
        self._pool: cf.ProcessPoolExecutor | None = None
        self._size = 0  # the pool's worker processes
        self._folder: SharedFolder | None = None  # where the workers share their results
        self._ahead: cf.Future | None = None  # the last piece of :meth:`ahead`

    def task_for(self, caller: str, robot: Robot, path: Path, task: Task | None = None) -> Task:
        """The workers' task, for ``caller``'s work on ``robot``, ``path`` and ``task`` (``None``: any).

        Raises:
            ValueError: the workers were started for another robot, path or task.
        """
        context = self.context
        if not (context.robot is robot and context.path is path and task in (None, context.task)):
            raise ValueError(f"{caller}: the workers were started for another robot, path or task")
        return context.task

    def map(self, fn: Callable[[Context, Any], Any], pieces: Sequence[Any],
            done: Callable[[int, Any], None] | None = None) -> list:
        """``fn(context, piece)`` of every piece, in order (``fn`` a module-level function); ``done(k,
        result)`` is called as each piece ``k`` finishes. With ``j`` > 1 jobs for ``n`` pieces this process
        works on the first piece and the last ``ceil(n / j) - 1`` (its results need no sending), while the
        workers (one job fewer) take the others in order."""
        results: list = [None] * len(pieces)

        def finish(k: int, result: Any) -> None:
            results[k] = result
            if done:
                done(k, result)

        jobs = self.processes(len(pieces))
        if jobs <= 1:
            for k, piece in enumerate(pieces):
                finish(k, fn(self.context, piece))
            return results
        pool = self._started(jobs - 1)
        share = -(-len(pieces) // jobs)  # this process's: the first piece and the last share - 1
        theirs = range(1, len(pieces) - share + 1)
        futures = {pool.submit(_run_piece, fn, pieces[k]): k for k in theirs}
        try:
            for k in (0, *range(theirs.stop, len(pieces))):
                finish(k, fn(self.context, pieces[k]))
            for future in cf.as_completed(futures):
                finish(futures[future], unpack(future.result()))
        except BaseException:  # Ctrl-C or an error: the workers stopped, the pieces left dropped
            self.close(stop=True)
            raise
        return results

    def processes(self, pieces: int) -> int:
        """The processes :meth:`map` works on ``pieces`` pieces with (this one included)."""
        return default_jobs(pieces) if self.jobs is None else min(self.jobs, pieces)

    def ahead(self, fn: Callable[[Context, Any], Any], piece: Any) -> Ahead | None:
        """``fn(context, piece)`` started on a worker, for this process to take if it turns out to need it
        (work done ahead; a :meth:`map` after it waits for it); ``None`` where no worker was started (none is
        forked for it: the fork would cost this process about what it saves), while an earlier such piece is
        still running, or where the workers are gone (killed)."""
        last = self._ahead
        if self._pool is None or (last is not None and not last.done()):
            return None
        if last is not None and not last.cancelled() and last.exception() is None:
            discard(last.result())  # not taken: its shared file goes
        try:
            self._ahead = self._pool.submit(_run_piece, fn, piece)
        except (cf.BrokenExecutor, RuntimeError):
            return None
        return Ahead(self._ahead)

    def _started(self, size: int) -> cf.ProcessPoolExecutor:
        """The pool, with at least ``size`` workers (a smaller one is replaced)."""
        if self._pool is not None and self._size < size:
            self.close()
        if self._pool is None:
            _join_closing()  # no fork while an earlier pool's threads may still run (a child could deadlock)
            robot, path, task = self.context
            self._folder = shared_folder()
            folder = None if self._folder is None else self._folder.path
            self._pool = cf.ProcessPoolExecutor(max_workers=size, initializer=_start_worker,
                                                initargs=(robot, path, task, folder))
            self._size = size
        return self._pool

    def close(self, stop: bool = False) -> None:
        """Shut the workers down: they exit once their pieces are done, while this process goes on (a worker's
        exit costs 6-10 ms); with ``stop``, or while a piece of :meth:`ahead` is still running, at once (the
        pieces they are on, and the queued ones, dropped), and this process waits for them to be gone."""
        if self._pool is None:
            return
        stop = stop or (self._ahead is not None and not self._ahead.done())  # no one will take it
        if stop:  # (the executor's own table of its processes: it has no public way to stop them)
            for process in list((getattr(self._pool, "_processes", None) or {}).values()):
                process.terminate()
        if stop:
            self._pool.shutdown(wait=True, cancel_futures=True)
        else:
            _close_later(self._pool)
        if self._folder is not None:
            self._folder.remove()
        self._pool, self._size, self._folder, self._ahead = None, 0, None, None

    def __enter__(self) -> Workers:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
