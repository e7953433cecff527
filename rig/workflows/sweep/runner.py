"""Run cells on Dask: a local cluster by default, a running cluster by address.

Dask (``dask.distributed``, extra ``[sweep]``) does the scheduling, the
transport and the rescheduling of a killed worker's cells; this module only
connects, keeps a bounded window of cells submitted (so that neither the
client nor any worker holds more than the cells in flight), and hands each
finished cell to a callback as its future completes.

* ``scheduler`` ``None`` or ``"local"``: distributed's ``SubprocessCluster``
  (``workers`` workers of one thread each, on 127.0.0.1), closed at the end.
  Its scheduler and workers are fresh interpreters (``python -m dask spec``)
  that never import the caller's ``__main__``, so ``rig.sweep`` works from a
  plain script with no ``if __name__ == "__main__":`` guard; a function the
  script defines reaches them by value (cloudpickle). A ``LocalCluster``
  would start its workers by multiprocessing's ``spawn``, which re-runs the
  script in every worker (and ``fork`` forks a process that already runs
  threads). Where the rig is itself inside such a re-run (``__mp_main__``: a
  multiprocessing child of an unguarded script), :func:`connect` raises a
  :class:`rig.errors.RigError` saying what to add.
* an address (``tcp://host:8786``; also from ``DASK_SCHEDULER_ADDRESS``): a
  cluster started with Dask's own ``dask scheduler`` / ``dask worker``, or by
  dask-jobqueue / dask-kubernetes; its workers need the rig installed.
"""

from __future__ import annotations

import logging
import os
import shutil
import signal
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from rig.errors import OutputError, ParameterError, RigError

#: Seconds to wait for a scheduler to answer before refusing the address.
CONNECT_TIMEOUT_S = 20.0
#: Most local worker processes per core: a cell is one thread of MuJoCo and NumPy, so
#: beyond a few per core a worker only waits for a core, and each is a Python process.
WORKERS_PER_CORE_MAX = 2
#: Cells kept submitted per worker thread (enough to keep every thread busy).
IN_FLIGHT_PER_THREAD = 2
#: Cells kept submitted at least (a cluster that is still starting its workers).
IN_FLIGHT_MIN = 8
#: Seconds a held signal waits before a repeat of it is raised at once (inside a long call,
#: a cluster's start); above run_cells' poll (0.5 s), so a quick double Ctrl-C is still held.
SIGNAL_INSIST_S = 1.0


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def scheduler_address(scheduler: str | None) -> str | None:
    """None for a local cluster, else the address (``scheduler`` or DASK_SCHEDULER_ADDRESS)."""
    if scheduler is None:
        scheduler = os.environ.get("DASK_SCHEDULER_ADDRESS") or "local"
    s = str(scheduler).strip()
    if s == "local":
        return None
    if "://" not in s and ":" not in s:
        raise ParameterError(f"scheduler={scheduler!r} is not 'local' or an address; "
                             "allowed: 'local', or 'tcp://HOST:PORT' (e.g. tcp://10.0.0.5:8786)",
                             arguments=("scheduler",))
    return s


def _distributed():
    try:
        import distributed
    except ImportError:
        raise ParameterError("rig sweep needs Dask: pip install 'virtual-muscle-rig[sweep]' "
                             "(dask[distributed], pyarrow, pandas)") from None
    return distributed


@dataclass
class Connection:
    """A Dask client and, for a local run, the cluster it started (closed by :meth:`close`)."""

    client: object
    cluster: object | None
    address: str
    scratch: str | None = None        # the local cluster's own folder, removed at close

    @property
    def dashboard(self) -> str | None:
        try:
            return self.client.dashboard_link
        except Exception:   # noqa: BLE001 - no dashboard (bokeh absent) is not an error
            return None

    def threads(self) -> int:
        try:
            return int(sum(self.client.nthreads().values()))
        except Exception:   # noqa: BLE001 - a scheduler that is busy answers later
            return 0

    def close(self) -> None:
        for thing in (self.client, self.cluster):
            if thing is None:
                continue
            try:
                thing.close(timeout=10)
            except TypeError:
                thing.close()
            except Exception:   # noqa: BLE001 - closing after a failure: best effort
                pass
        if self.scratch is not None:
            shutil.rmtree(self.scratch, ignore_errors=True)


#: What a script that starts processes by multiprocessing must add (see refuse_rerun).
GUARD_ADVICE = ('put the script\'s top-level code under  if __name__ == "__main__":  '
                "(multiprocessing's spawn and forkserver start methods re-run the main script "
                "in every child process, and that re-run must not start a sweep)")


def refuse_rerun() -> None:
    """Refuse to start a local cluster inside a multiprocessing child's re-run of a script.

    multiprocessing's ``spawn`` and ``forkserver`` import the parent's main
    script again in each child as ``__mp_main__``; an unguarded ``rig.sweep``
    there would start a cluster per child. The rig's own local cluster never
    does this (its workers are fresh interpreters), but a script that uses
    multiprocessing itself (a Pool, a LocalCluster of its own) does.
    """
    import sys
    main = sys.modules.get("__main__")
    if getattr(main, "__name__", "__main__") == "__mp_main__":
        raise RigError("rig.sweep was called while a multiprocessing child process re-ran "
                       f"the main script; {GUARD_ADVICE}")


def local_workers(workers: int | None, cells: int | None = None) -> int:
    """Worker processes of a local cluster: ``workers`` (default: the cores), at most the cells.

    ``workers`` above :data:`WORKERS_PER_CORE_MAX` per core is refused
    (ParameterError naming ``workers=``, the cap and the cores); more than
    ``cells`` (the cells left to run) start no more processes than cells.
    """
    cores = default_workers()
    cap = WORKERS_PER_CORE_MAX * cores
    n = cores if workers is None else int(workers)
    if n > cap:
        raise ParameterError(f"workers={n} is more than this machine can run: at most {cap} "
                             f"({WORKERS_PER_CORE_MAX} per core on the {cores} core(s) this "
                             f"process may use); allowed: an integer from 1 to {cap}")
    return max(1, min(n, cells)) if cells is not None else n


def connect(scheduler: str | None, workers: int | None, cells: int | None = None) -> Connection:
    """A client on a new local cluster (``scheduler`` None/"local") or on ``scheduler``.

    A local cluster has :func:`local_workers` processes (``cells``: the cells to run).
    """
    dd = _distributed()
    address = scheduler_address(scheduler)
    if address is None:
        refuse_rerun()
        n = local_workers(workers, cells)
        import tempfile
        from distributed.deploy.subprocess import SubprocessCluster
        # the scheduler's address file and the workers' own folders in a folder of ours,
        # removed at close (distributed leaves its own in the temporary directory when it
        # kills the scheduler, and a worker-* folder in dask-scratch-space per worker)
        scratch = tempfile.mkdtemp(prefix="rig-dask-")
        try:
            cluster = SubprocessCluster(
                n_workers=n, threads_per_worker=1, host="127.0.0.1", dashboard_address=None,
                silence_logs=logging.ERROR,
                worker_kwargs={"silence_logs": logging.ERROR, "local_directory": scratch},
                scheduler_kwargs={"scheduler_file": os.path.join(scratch, "scheduler.json")})
        except BaseException:
            shutil.rmtree(scratch, ignore_errors=True)
            raise
        try:
            client = dd.Client(cluster)
        except BaseException:
            cluster.close()
            shutil.rmtree(scratch, ignore_errors=True)
            raise
        return Connection(client, cluster, cluster.scheduler_address, scratch)
    who = probe(address, CONNECT_TIMEOUT_S)
    if who != "Scheduler":
        raise ParameterError(f"scheduler={address!r} is not a Dask scheduler ({who}); allowed: "
                             "the address of a running 'dask scheduler', or "
                             "scheduler=\"local\"")
    try:
        client = dd.Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError, MemoryError) as exc:
        raise ParameterError(f"scheduler={address!r}: no Dask scheduler answers there "
                             f"({type(exc).__name__}: {exc}); start one with 'dask scheduler' "
                             "or use scheduler=\"local\"") from None
    return Connection(client, None, address)


def probe(address: str, timeout_s: float) -> str:
    """What answers at ``address``: ``"Scheduler"`` for a Dask scheduler, else why not.

    Asks Dask's ``identity`` in Dask's own protocol, the whole exchange bounded
    by ``timeout_s`` (s): a port that never answers (an HTTP server waiting
    for its request) would otherwise hold ``Client`` past its own timeout, and
    one that answers in another protocol (an SSH banner, HTTP) is read by Dask
    as a frame of exabytes (MemoryError). Runs in a thread of its own, so a
    caller's running event loop (a notebook) is not touched.
    """
    import asyncio
    import threading

    async def ask():
        from distributed.comm import connect as open_comm
        comm = await open_comm(address, timeout=timeout_s)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    out: dict = {}

    def run() -> None:
        try:
            out["reply"] = asyncio.run(asyncio.wait_for(ask(), timeout_s))
        except Exception as exc:   # noqa: BLE001 - whatever answers there, it is not Dask
            out["error"] = exc

    t = threading.Thread(target=run, name="rig-probe-scheduler", daemon=True)
    t.start()
    t.join(timeout_s + 5.0)
    reply, exc = out.get("reply"), out.get("error")
    if isinstance(reply, dict) and reply.get("type") == "Scheduler":
        return "Scheduler"
    if isinstance(reply, dict) and reply.get("type"):
        return f"it is a Dask {reply['type']}"
    if t.is_alive() or isinstance(exc, (TimeoutError, asyncio.TimeoutError)):
        return f"no answer within {timeout_s:g} s"
    if isinstance(exc, (MemoryError, ValueError, TypeError, KeyError)) or reply is not None:
        return "it answers, but not in Dask's protocol"
    return f"{type(exc).__name__}: {exc}"


@dataclass
class SignalsHeld:
    """SIGINT and SIGTERM held off Dask's blocking calls (a context manager).

    Every blocking client call (``wait``, ``result``, ``nthreads``, ``cancel``,
    ``close``, a local cluster's start) is distributed's ``sync()``: the main
    thread waits on an event while the client's event-loop thread runs the
    call. A KeyboardInterrupt raised in that wait makes ``sync()`` schedule a
    ``cancel`` callback on the loop, which fails when the call had not started
    yet (NameError on its unset ``future``), and tornado logs that traceback on
    stderr beside the command's own line. Inside this context a signal is only
    noted; :meth:`deliver`, called between Dask calls, hands it to the handler
    that was in place (rig's: KeyboardInterrupt for SIGINT, Terminated for
    SIGTERM), and leaving the context delivers one still held. A signal that
    comes when one has been held for :data:`SIGNAL_INSIST_S` is delivered at
    once (the user insists while a long call, such as a cluster's start, runs);
    signals during the cleanup after a delivery are merged into it. Outside the
    main thread, or for a signal without a Python handler (SIG_DFL, SIG_IGN),
    nothing is held.
    """

    previous: dict = field(default_factory=dict)
    pending: tuple | None = None
    since: float = 0.0                  # time.monotonic() of the held signal
    delivering: bool = False

    def __enter__(self) -> SignalsHeld:
        if threading.current_thread() is not threading.main_thread():
            return self
        for signum in (signal.SIGINT, signal.SIGTERM):
            handler = signal.getsignal(signum)
            if callable(handler):
                try:
                    signal.signal(signum, self._hold)
                except ValueError:   # not the main interpreter's main thread
                    continue
                self.previous[signum] = handler
        return self

    def __exit__(self, kind, exc, tb) -> bool:
        for signum, handler in self.previous.items():
            signal.signal(signum, handler)
        self.deliver()      # raising here chains an exception in flight as its context
        return False

    def _hold(self, signum, frame) -> None:
        if self.delivering:             # already stopping: cleanup is bounded, let it end
            return
        if self.pending is None:
            self.pending, self.since = (signum, frame), time.monotonic()
        elif time.monotonic() - self.since >= SIGNAL_INSIST_S:
            self.pending = (signum, frame)   # asked again in a long call: do not wait
            self.deliver()

    def deliver(self) -> None:
        """Hand a held signal to its own handler now (it raises); call between Dask calls."""
        if self.pending is None:
            return
        signum, frame = self.pending
        self.pending = None
        handler = self.previous.get(signum)
        if callable(handler):
            self.delivering = True
            handler(signum, frame)
            self.delivering = False     # a handler that only takes note: keep holding


def signals_held() -> SignalsHeld:
    """A :class:`SignalsHeld`: ``with signals_held() as held: ... held.deliver() ...``."""
    return SignalsHeld()


def run_cells(conn: Connection, todo: Iterable[int], submit_args: Callable[[int], tuple],
              on_done: Callable[[int, object, BaseException | None], None], *,
              key_prefix: str, poll_s: float = 0.5,
              checkpoint: Callable[[], None] | None = None) -> None:
    """Run every cell of ``todo``; call ``on_done(index, result, error)`` as each completes.

    ``submit_args(index)`` gives ``(function, payload)``: a module-level
    function (importable on the workers) and its picklable argument. ``error``
    is the exception Dask reports for a cell that could not run (a worker
    that died too often: ``KilledWorker``); the task's own failures are part
    of its result. On any exception (Ctrl-C included) the cells in flight
    are cancelled and the exception propagates; those already handed to
    ``on_done`` are kept by the caller. ``checkpoint()`` is called between
    Dask calls, at least every ``poll_s`` (s): :meth:`SignalsHeld.deliver`
    raises a signal held off those calls there.
    """
    dd = _distributed()
    queue = iter(todo)
    pending: dict = {}
    exhausted = False

    def top_up() -> None:
        nonlocal exhausted
        want = max(IN_FLIGHT_MIN, IN_FLIGHT_PER_THREAD * conn.threads())
        while not exhausted and len(pending) < want:
            try:
                idx = next(queue)
            except StopIteration:
                exhausted = True
                return
            fn, payload = submit_args(idx)
            fut = conn.client.submit(fn, payload, key=f"{key_prefix}-{idx}", pure=False)
            pending[fut] = idx

    try:
        top_up()
        while pending:
            if checkpoint is not None:
                checkpoint()            # a held signal lands here, outside Dask's sync()
            try:
                done, _ = dd.wait(list(pending), timeout=poll_s, return_when="FIRST_COMPLETED")
            except TimeoutError:        # none finished yet: a chance for a signal to land
                continue
            for fut in done:
                idx = pending.pop(fut)
                if fut.status == "finished":
                    on_done(idx, fut.result(), None)
                elif fut.status == "cancelled":
                    raise OutputError("the Dask scheduler cancelled the cells (was it closed or "
                                      "restarted?); committed cells are kept: run again with "
                                      "resume=True (rig sweep: --resume)")
                else:
                    on_done(idx, None, fut.exception())
                fut.release()
            top_up()
    except BaseException:
        futs = list(pending)
        if futs:
            try:
                conn.client.cancel(futs, force=True)
            except Exception:   # noqa: BLE001 - the client may already be gone
                pass
        raise

