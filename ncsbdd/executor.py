"""One interface for running a function over chunks of work: serially, on processes, on Dask.

The abstraction splits its flow pass into chunks of grid-point x input pairs
(`abstraction.flow_table`); an `Executor` maps a function over those chunks and returns the
results in chunk order, whoever computed them. The caller decides the chunks, so the result
never depends on the executor: the same chunks give the same numpy computations, bit for bit.

    with Executor.processes(4) as ex:
        results = ex.map(fn, chunks)          # [fn(c) for c in chunks], on 4 processes

Three kinds:

- `Executor.serial()`: in this process, one chunk after the other.
- `Executor.processes(k)`: `k` processes on this machine. Where the platform can fork (Linux),
  each `map` forks its pool with `fn` already in the workers' memory, so `fn` need not be
  picklable (a plant from a `.ncs` file or a lambda works); elsewhere `fn` must be picklable.
  The chunks and the results are pickled.
- `Executor.dask(address)` or `Executor.dask(local=k)`: a `dask.distributed` cluster, reached at
  a scheduler address or started on this machine for the executor's lifetime. `fn` and the
  chunks travel by cloudpickle; the workers must have `ncsbdd` installed (same version).
  Dask is an optional extra: ``pip install 'ncsbdd[dask]'``; nothing here imports it before
  a Dask executor is made. A local cluster's workers are spawned processes that import the
  main module again: a script that starts one keeps its work under
  ``if __name__ == "__main__":`` (the `ncsbdd` command and pytest do).

`from_options(workers, scheduler, dask_local)` is the one place where the user's options
(`--workers`, `--scheduler`, `--dask-local`) become an executor.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import pickle
from numbers import Integral
from typing import Any, Callable, Iterable

from .errors import NcsbddError, ParameterError

__all__ = ["Executor", "ExecutorError", "from_options", "check_options", "default_workers", "DASK_TIMEOUT_S"]

#: seconds to wait for a Dask scheduler (and its first worker) before giving up: a local cluster
#: starts in a few seconds on this 2-core machine; a scheduler silent for longer is taken as down
DASK_TIMEOUT_S = 10.0
#: Dask settings for the local clusters started here. Dask's nanny starts each worker process
#: with MALLOC_TRIM_THRESHOLD_=65536, which turns off glibc's adaptive mmap threshold: every
#: megabyte-sized numpy temporary of the RK4 pass is then mapped and unmapped afresh, and the
#: flow pass ran 2x to 5x slower than serially here; unset, it runs at the serial speed per
#: worker. The statistical profiler of a worker takes the GIL every 10 ms (3x slower flow in
#: threads). Remote workers keep their own settings: start them as `dask worker ADDRESS
#: --no-nanny` (no such variable set) for the same speed.
LOCAL_DASK_CONFIG = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
                     "distributed.worker.profile.enabled": False}


class ExecutorError(NcsbddError):
    """An executor that cannot run: Dask missing, a scheduler out of reach, a worker lost."""


class Executor:
    """Maps a function over chunks, in order; made by `serial`, `processes` or `dask`.

    Use it as a context manager (or call `close`): a Dask executor closes its client and the
    local cluster it started. Process pools live for one `map` call each.

    Attributes
    ----------
    kind : {"serial", "processes", "dask"}
    workers : int
        How many chunks run at once (for a remote scheduler: its workers when connected).
    local_workers : int
        How many of those run on this machine (0 for a remote Dask scheduler): the memory
        guard counts one chunk's scratch memory per local worker.
    """

    def __init__(self, kind: str, workers: int, local_workers: int, client: Any = None,
                 cluster: Any = None, address: str | None = None):
        self.kind, self.workers, self.local_workers = kind, workers, local_workers
        self._client, self._cluster, self.address = client, cluster, address

    # ---- constructors ------------------------------------------------------------------------

    @classmethod
    def serial(cls) -> "Executor":
        """Run every chunk in this process, in order."""
        return cls("serial", 1, 1)

    @classmethod
    def processes(cls, workers: int) -> "Executor":
        """Run the chunks on `workers` processes of this machine.

        Parameters
        ----------
        workers : int
            At least 1; 1 runs in this process.

        Raises
        ------
        ParameterError
            When `workers` is not a positive integer.
        """
        _check_count("workers", workers)
        return cls("processes", int(workers), int(workers))

    @classmethod
    def dask(cls, address: str | None = None, local: int | None = None, processes: bool = True,
             timeout: float | None = None) -> "Executor":
        """Run the chunks on a `dask.distributed` cluster.

        Parameters
        ----------
        address : str, optional
            A running scheduler, e.g. ``"tcp://host:8786"``.
        local : int, optional
            Instead of `address`: start a `LocalCluster` of `local` workers (one thread each)
            on this machine, closed with the executor.
        processes : bool
            The local cluster's workers are processes (default) or threads of this process
            (quick to start; the flow pass is numpy, which releases the GIL only in part).
        timeout : float, optional
            Seconds to wait for the scheduler and its first worker (default `DASK_TIMEOUT_S`).

        Raises
        ------
        ParameterError
            Unless exactly one of `address` and `local` is given, `local` a positive integer.
        ExecutorError
            When dask is not installed, or no scheduler (or no worker) answers at `address`
            within `timeout` seconds.
        """
        if (address is None) == (local is None):
            raise ParameterError("Executor.dask", "address", "give a scheduler address or local=K, not both "
                                 f"or neither (got address={address!r}, local={local!r})")
        if local is not None:
            _check_count("dask_local", local)
        elif not isinstance(address, str) or not address.strip():
            raise ParameterError("Executor.dask", "address", f"expected a scheduler address such as "
                                 f"'tcp://host:8786', got {address!r}")
        timeout = DASK_TIMEOUT_S if timeout is None else float(timeout)
        distributed = _import_distributed()
        if local is not None:
            import dask
            with dask.config.set(LOCAL_DASK_CONFIG):
                cluster = distributed.LocalCluster(n_workers=int(local), threads_per_worker=1,
                                                   processes=processes, dashboard_address=":0",
                                                   silence_logs=logging.ERROR)
            client = distributed.Client(cluster, timeout=timeout)
            return cls("dask", int(local), int(local), client, cluster, cluster.scheduler_address)
        address = address.strip()
        try:
            client = distributed.Client(address, timeout=timeout)
        except (OSError, TimeoutError, ValueError) as exc:
            why = "" if "timed out" in str(exc).lower() else f" ({type(exc).__name__}: {exc})"
            raise ExecutorError(f"cannot reach the Dask scheduler at {address} within {timeout:g} s{why}; "
                                "start one there with `dask scheduler` and `dask worker ADDRESS`, or "
                                "drop --scheduler") from None
        try:
            client.wait_for_workers(1, timeout=timeout)
        except (OSError, TimeoutError) as exc:
            client.close()
            raise ExecutorError(f"the Dask scheduler at {address} has no worker after {timeout:g} s "
                                f"({type(exc).__name__}); start one with `dask worker {address}`") from None
        workers = len(client.scheduler_info().get("workers", {})) or 1
        return cls("dask", workers, 0, client, None, address)

    # ---- use -----------------------------------------------------------------------------------

    def map(self, fn: Callable[[Any], Any], chunks: Iterable[Any],
            done: Callable[[int], None] | None = None) -> list:
        """`[fn(c) for c in chunks]`, computed by this executor's workers.

        Parameters
        ----------
        fn : callable
            One argument, a chunk. For processes without fork and for Dask it must be picklable
            (by pickle, resp. cloudpickle).
        chunks : iterable
            Picklable chunk descriptions (small: index ranges, not data).
        done : callable, optional
            `done(i)` is called in this process when chunk `i` is finished (any order), e.g.
            to advance a progress bar.

        Returns
        -------
        list
            The results in the order of `chunks`.

        Raises
        ------
        ExecutorError
            When a worker process dies (killed for memory, for example) or `fn` cannot be sent.
            An exception raised by `fn` itself is re-raised as it is.
        """
        chunks = list(chunks)
        done = done or (lambda i: None)
        if self.kind == "dask":
            return self._map_dask(fn, chunks, done)
        if self.kind == "serial" or self.workers == 1 or len(chunks) <= 1:
            out = []
            for i, chunk in enumerate(chunks):
                out.append(fn(chunk))
                done(i)
            return out
        return self._map_processes(fn, chunks, done)

    def _map_processes(self, fn, chunks: list, done) -> list:
        # here, not at import: `concurrent.futures.process` is a tenth of `import ncsbdd`
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
        from concurrent.futures.process import BrokenProcessPool

        if "fork" in multiprocessing.get_all_start_methods():
            # the forked workers inherit fn: nothing of it is pickled, closures work
            context, initializer, initargs, task, args = multiprocessing.get_context("fork"), _install, (fn,), \
                _run_installed, chunks
        else:
            try:
                pickle.dumps(fn)
            except Exception as exc:
                raise ExecutorError(f"processes without fork need a picklable function; {exc}. Give a plant "
                                    "whose f is a module-level function, or use workers=1 or Dask") from None
            context, initializer, initargs, task, args = None, None, (), fn, chunks
        out: list = [None] * len(chunks)
        pool = ProcessPoolExecutor(max_workers=min(self.workers, len(chunks)), mp_context=context,
                                   initializer=initializer, initargs=initargs)
        try:
            pending = {pool.submit(task, chunk): i for i, chunk in enumerate(args)}
            while pending:
                finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in finished:
                    i = pending.pop(future)
                    out[i] = future.result()
                    done(i)
        except BrokenProcessPool:
            raise ExecutorError(f"a worker process died (out of memory?) while computing {len(chunks)} chunks "
                                f"on {self.workers} processes; try fewer --workers") from None
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        return out

    def _map_dask(self, fn, chunks: list, done) -> list:
        distributed = _import_distributed()
        try:
            futures = self._client.map(fn, chunks, pure=False)
        except Exception as exc:  # cloudpickle refuses something in fn
            raise ExecutorError(f"cannot send the work to Dask: {type(exc).__name__}: {exc}") from None
        index = {future.key: i for i, future in enumerate(futures)}
        try:
            for future in distributed.as_completed(futures):
                future.result()  # re-raises fn's own exception here
                done(index[future.key])
            return self._client.gather(futures)
        finally:
            for future in futures:
                future.release()

    def close(self) -> None:
        """Close the Dask client and the local cluster this executor started (else nothing)."""
        if self._client is not None:
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    def __enter__(self) -> "Executor":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        where = f", address={self.address!r}" if self.address else ""
        return f"Executor({self.kind!r}, workers={self.workers}{where})"


# ---- the user's options ----------------------------------------------------------------------


def check_options(workers: int | None = None, scheduler: str | None = None,
                  dask_local: int | None = None) -> int:
    """Validate the executor options without starting anything.

    Parameters
    ----------
    workers : int, optional
        Processes on this machine (1: serial).
    scheduler : str, optional
        A Dask scheduler address.
    dask_local : int, optional
        Workers of a local Dask cluster.

    Returns
    -------
    int
        How many chunks will run at once on this machine (for the memory guard).

    Raises
    ------
    ParameterError
        For more than one of the three, or a count that is not a positive integer.
    """
    given = [name for name, value in (("workers", workers), ("scheduler", scheduler),
                                      ("dask_local", dask_local)) if value is not None]
    if len(given) > 1:
        raise ParameterError("abstract", given[1], f"give one of workers, scheduler and dask_local, "
                             f"got {' and '.join(given)}")
    if workers is not None:
        _check_count("workers", workers)
        return int(workers)
    if dask_local is not None:
        _check_count("dask_local", dask_local)
        return int(dask_local)
    if scheduler is not None:
        if not isinstance(scheduler, str) or not scheduler.strip():
            raise ParameterError("abstract", "scheduler", f"expected an address such as 'tcp://host:8786', "
                                 f"got {scheduler!r}")
        return 1  # the results arrive here one chunk at a time
    return 1


def from_options(workers: int | None = None, scheduler: str | None = None,
                 dask_local: int | None = None) -> Executor:
    """The executor the options ask for: serial by default.

    Parameters
    ----------
    workers : int, optional
        `Executor.processes(workers)`.
    scheduler : str, optional
        `Executor.dask(scheduler)`.
    dask_local : int, optional
        `Executor.dask(local=dask_local)`.

    Returns
    -------
    Executor
        To be closed (use `with`).

    Raises
    ------
    ParameterError, ExecutorError
        As `check_options`, `Executor.processes` and `Executor.dask`.
    """
    check_options(workers, scheduler, dask_local)
    if workers is not None:
        return Executor.processes(workers)
    if scheduler is not None:
        return Executor.dask(scheduler)
    if dask_local is not None:
        return Executor.dask(local=dask_local)
    return Executor.serial()


def default_workers() -> int:
    """The cores this process may use (for benchmarks and defaults chosen by callers).

    Returns
    -------
    int
        `len(os.sched_getaffinity(0))` where it exists, else `os.cpu_count()`.
    """
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _check_count(name: str, value) -> None:
    if isinstance(value, bool) or not isinstance(value, Integral) or value < 1:
        raise ParameterError("abstract", name, f"must be a positive integer (1 or more), got {value!r}")


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise ExecutorError("Dask is not installed: pip install 'ncsbdd[dask]' "
                            "(it brings dask[distributed])") from None
    return distributed


_INSTALLED: Callable | None = None


def _install(fn: Callable) -> None:
    """Pool initializer: keep `fn` in the worker (inherited by fork, never pickled)."""
    global _INSTALLED
    _INSTALLED = fn


def _run_installed(chunk):
    return _INSTALLED(chunk)
