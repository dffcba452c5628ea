"""Run a sweep's cases on Dask: a LocalCluster of single-threaded worker processes by default,
or any running scheduler (`dask scheduler`, dask-jobqueue, Kubernetes) by address. A worker
imports Drake and loads the compiled kernels once and then runs many cases; each case travels
as its resolved scenario and comes back as its small summary (the logs stay in the worker)."""

import contextlib
import logging
import os
import re
import signal
import time
import traceback
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from hapc_drake.cli.common import CommandError
from hapc_drake.config.scenario import LoadedScenario
from hapc_drake.config.typed_yaml import clipped, short


@dataclass
class CaseResult:
    """What a case sends back: its summary (None if it failed), the error, its wall times."""

    case: str
    summary: dict | None
    error: str = ""
    wall_s: dict[str, float] = field(default_factory=dict)


def run_case(case: str, loaded: LoadedScenario, keep: str | None = None,
             animation: bool = True) -> CaseResult:
    """In a worker: simulate one case and summarise it exactly as `hapc simulate` does (with
    `keep`, also write its whole results folder there, animation.html unless not `animation`);
    a failure is returned, not raised, so the other cases go on."""
    started = time.perf_counter()
    try:
        from hapc_drake.results.tables import align, summary
        from hapc_drake.sim.simulate import simulate

        log = simulate(loaded)
        done = time.perf_counter()
        if keep is not None:
            from hapc_drake.run_folder import write_run_folder

            out = Path(keep)
            out.mkdir(parents=True, exist_ok=False)
            result = write_run_folder(out, loaded, log, animation).summary
        else:
            result = summary(align(log, len(loaded.scenario.channels)), loaded, log.wall_s)
        wall = dict(log.wall_s, summarise=time.perf_counter() - done,
                    case=time.perf_counter() - started)
        return CaseResult(case, result, wall_s=wall)
    except Exception as err:  # recorded in cases.csv; the traceback goes to the case's folder
        detail = traceback.format_exc()
        return CaseResult(case, None, f"{type(err).__name__}: {err}", {"traceback": detail})


@dataclass
class Cluster:
    """The Dask client and, for an embedded run, the LocalCluster it owns."""

    client: object
    local: object | None
    workers: int

    def close(self) -> None:
        """Close the client, and stop the embedded cluster's workers."""
        self.client.close()
        if self.local is not None:
            self.local.close()


SCHEDULER_ADDRESS = re.compile(r"(?:(tcp|tls|ucx)://)?([A-Za-z0-9._-]+|\[[0-9A-Fa-f:.]+\])"
                               r":(\d{1,5})")
SCHEDULER_SCHEMES = ("tcp", "tls", "ucx")
CONNECT_TIMEOUT_S = 10


def scheduler_address(text: str) -> str:
    """`--scheduler`'s value checked: [SCHEME://]HOST:PORT, SCHEME one of SCHEDULER_SCHEMES
    (default tcp), PORT 1 to 65535; ValueError (argparse's one line) otherwise."""
    match = SCHEDULER_ADDRESS.fullmatch(text)
    if match is None or not 0 < int(match.group(3)) < 65536:
        raise ValueError(f"must be [SCHEME://]HOST:PORT with SCHEME one of "
                         f"{', '.join(SCHEDULER_SCHEMES)} and PORT 1 to 65535, e.g. "
                         f"tcp://10.0.0.5:8786 (got {short(text)})")
    return text


def connect(scheduler: str | None, workers: int | None) -> Cluster:
    """A client of the scheduler at `scheduler` (scheduler_address), or of a new LocalCluster
    of `workers` single-threaded processes (default: one per CPU); a scheduler that does not
    answer within CONNECT_TIMEOUT_S is a CommandError."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
        except (OSError, TimeoutError, ValueError) as err:
            raise CommandError(f"--scheduler {scheduler}: no Dask scheduler answered within "
                               f"{CONNECT_TIMEOUT_S} s ({clipped(str(err), 120)})") from None
        return Cluster(client, None, len(client.scheduler_info()["workers"]))
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # the workers inherit it
    n = workers or len(os.sched_getaffinity(0))
    local = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                         dashboard_address=None, silence_logs=logging.ERROR)
    client = Client(local)
    client.register_plugin(_ctrl_c_is_the_sweeps())
    return Cluster(client, local, n)


def _ctrl_c_is_the_sweeps():
    """A worker plugin for the embedded cluster's workers: they ignore SIGINT. A terminal's
    Ctrl-C reaches the whole process group; the sweep handles it (it stops, keeps what is done,
    closes the cluster), and each worker would otherwise print a KeyboardInterrupt traceback."""
    from distributed import WorkerPlugin

    class IgnoreCtrlC(WorkerPlugin):
        name = "hapc-ignore-ctrl-c"

        def setup(self, worker) -> None:
            with contextlib.suppress(ValueError):  # not the worker's main thread: leave it
                signal.signal(signal.SIGINT, signal.SIG_IGN)

    return IgnoreCtrlC()


def run_cases(cluster: Cluster, cases: list[tuple[str, LoadedScenario, str | None]],
              on_result: Callable[[CaseResult], None], animation: bool = True) -> None:
    """Submit every (case id, resolved scenario, keep folder) and hand each result to
    `on_result` as it arrives (in completion order); a kept folder gets animation.html unless
    not `animation`."""
    from distributed import as_completed

    run = uuid.uuid4().hex[:8]  # task keys unique to this call (a scheduler may be shared)
    futures = [cluster.client.submit(run_case, case, loaded, keep, animation,
                                     key=f"hapc-case-{case}-{run}", pure=False)
               for case, loaded, keep in cases]
    try:
        for future in as_completed(futures):
            on_result(future.result())
            future.release()
    except BaseException:  # Ctrl-C, or a lost scheduler: the cases not run yet are cancelled
        cluster.client.cancel([f for f in futures if not f.done()])
        raise
