"""Where Monte-Carlo chunks run: local loky processes or a Dask cluster, both through joblib.

- ``loky`` (default): `workers` local processes (joblib's reusable loky executor; with one
  worker the chunks run in the calling process).
- ``dask``: joblib's Dask backend on a ``distributed.Client``. With `scheduler` set (e.g.
  ``tcp://10.0.0.5:8786``) it connects to that running cluster and uses all its workers;
  without, it starts a local cluster of `workers` single-threaded processes for the run.
  dask is the optional extra ``pip install 'hpfcan[dask]'``, imported only here.

A scheduler address that is not ``[SCHEME://]HOST[:PORT]`` is refused before anything
starts. Workers are started with SIGINT blocked (:func:`hpfcan.study.workers.sigint_blocked`),
so a Ctrl-C reaches only the main process: local Dask workers while the cluster starts, loky
workers while the run's first tasks are handed out (:meth:`BackendInfo.starting_workers`; loky
starts its processes and its manager thread then, and both keep the mask). Loky workers are not
started ahead with a throw-away task: loky takes a worker's memory baseline after its first
task, and a baseline taken before the imports and numba compilations of a first chunk (several
hundred MB on a cold numba cache) made it replace the worker as "leaking".

Nothing here changes any number: every chunk is a pure function of the scenario and its
index (:func:`hpfcan.study.montecarlo.compute_chunk`).
"""

from __future__ import annotations

import logging
import re
from collections.abc import Iterator
from contextlib import (
    AbstractContextManager,
    ExitStack,
    contextmanager,
    nullcontext,
    suppress,
)
from dataclasses import dataclass, field
from typing import Any

from hpfcan.errors import BackendError, MissingDependencyError
from hpfcan.scenario.config import MonteCarloConfig
from hpfcan.study.workers import sigint_blocked

__all__ = ["BackendInfo", "check_backend", "parallel_backend", "CONNECT_TIMEOUT_S"]

#: A Dask address: optional scheme, a host name, IPv4 or bracketed IPv6 address, optional port.
_ADDRESS = re.compile(
    r"^((tcp|tls|ws|wss|ucx|inproc)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9][A-Za-z0-9._-]*)(:\d{1,5})?/?$"
)

#: How long to wait for a remote scheduler to answer [s]; a typo'd address fails after this.
CONNECT_TIMEOUT_S = 10.0


@dataclass(frozen=True)
class BackendInfo:
    """The backend a run uses: its name, its number of workers, and the joblib arguments."""

    name: str
    workers: int
    scheduler: str | None
    parallel_kwargs: dict[str, Any] = field(default_factory=dict)

    def starting_workers(self) -> AbstractContextManager[None]:
        """Wrap the call that hands out a run's first tasks: loky workers start in it."""
        return sigint_blocked() if self.name == "loky" and self.workers > 1 else nullcontext()

    def describe(self) -> str:
        """One line for the CLI."""
        where = f" at {self.scheduler}" if self.scheduler else ""
        return f"{self.name}{where}, {self.workers} worker{'s' if self.workers != 1 else ''}"


def check_backend(mc: MonteCarloConfig) -> None:
    """Refuse, before anything starts, a malformed scheduler address or a missing dask."""
    if mc.backend != "dask":
        return
    if mc.scheduler and not _ADDRESS.match(mc.scheduler):
        raise BackendError(
            f"--scheduler {mc.scheduler!r}: not a Dask scheduler address; give it as "
            "tcp://HOST:PORT, e.g. tcp://10.0.0.5:8786"
        )
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise MissingDependencyError(
            "montecarlo.backend: dask needs the optional dependency; "
            "install it with: pip install 'hpfcan[dask]'"
        ) from None


@contextmanager
def parallel_backend(mc: MonteCarloConfig) -> Iterator[BackendInfo]:
    """Set up the backend of `mc` for the duration of the block (and tear it down after)."""
    if mc.backend == "loky":
        kwargs = {"n_jobs": mc.workers, "backend": "loky"}
        yield BackendInfo("loky", mc.workers, None, kwargs)
        return
    check_backend(mc)
    import distributed
    from joblib import parallel_config

    with ExitStack() as stack:
        # SIGINT stays blocked until the workers are up: they inherit the mask
        mask = ExitStack() if mc.scheduler else sigint_blocked()
        with mask:
            if mc.scheduler:
                try:
                    client = stack.enter_context(
                        distributed.Client(
                            mc.scheduler, timeout=CONNECT_TIMEOUT_S, set_as_default=False
                        )
                    )
                except Exception as err:  # noqa: BLE001 - distributed raises many kinds here
                    _close_half_built_client(err, distributed.Client)
                    raise BackendError(
                        f"--scheduler {mc.scheduler}: cannot reach a Dask scheduler there ({err}); "
                        "check the address (tcp://HOST:PORT) and that `dask scheduler` is running"
                    ) from None
            else:
                cluster = stack.enter_context(
                    distributed.LocalCluster(
                        n_workers=mc.workers,
                        threads_per_worker=1,
                        processes=True,
                        dashboard_address=None,
                        # its HTTP server (health checks) on a free port, not a busy 8787
                        scheduler_kwargs={"dashboard_address": ":0"},
                        # a Ctrl-C or an error ends the run with one message, not worker logs
                        silence_logs=logging.CRITICAL,
                    )
                )
                client = stack.enter_context(distributed.Client(cluster, set_as_default=False))
            try:
                client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
            except TimeoutError:
                where = mc.scheduler or "localhost"
                raise BackendError(
                    f"the Dask cluster at {where} has no workers after {CONNECT_TIMEOUT_S:g} s; "
                    f"start some with `dask worker {mc.scheduler or 'ADDRESS'}`"
                ) from None
        workers = sum(client.nthreads().values())  # task slots: processes x threads
        stack.enter_context(parallel_config(backend="dask", client=client))
        yield BackendInfo("dask", workers, mc.scheduler, {"n_jobs": -1})


def _close_half_built_client(err: BaseException, client_type: type) -> None:
    """Close the Client whose constructor raised `err` (found in the traceback's frames).

    A Client that failed to connect (e.g. to a server that is no Dask scheduler) keeps its
    event loop; left to its ``__del__``, it tries to close for 20 s and then prints a
    TimeoutError traceback after hpfcan's one-line error. Closed here, briefly, it does not.
    """
    tb = err.__traceback__
    while tb is not None:
        candidate = tb.tb_frame.f_locals.get("self")
        if isinstance(candidate, client_type):
            with suppress(Exception):  # best effort: the error is reported anyway
                candidate.close(timeout=1)
            return
        tb = tb.tb_next
