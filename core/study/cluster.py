"""The Dask side of a study: local clusters, scheduler addresses, live workers.

`local_cluster` starts the workers of a study on this machine; a scheduler
address is checked before anything runs (`scheduler_problem`) and probed, so
a typo fails at once instead of after `CONNECT_TIMEOUT`; `alive_threads`
tells the runner when every worker has died (`WORKER_WAIT`).
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import socket
import threading
import time
from typing import Any

from core.errors import InputError, Problem
from core.study.point import error_text
from core.study.provenance import engine_version
from core.study.store import StudyResult
from core.threads import BLAS_ENV

#: How long to try to reach a scheduler, and to wait for its first worker (s);
#: a running study with no worker alive for `WORKER_WAIT` seconds stops.
CONNECT_TIMEOUT = 10.0

WORKER_WAIT = 60.0

#: The protocols of a Dask address (``tcp://host:port``; a bare ``host:port`` is tcp).
SCHEDULER_PROTOCOLS = ("tcp", "tls", "inproc", "ucx", "ws", "wss")

_HOST = re.compile(r"[A-Za-z0-9_.-]+")

_IPV6 = re.compile(r"[0-9A-Fa-f:.]+(%[A-Za-z0-9_.-]+)?")

_PORT = re.compile(r"[0-9]{1,5}")

_INPROC = re.compile(r"[\x21-\x7e]+")  # printable, no blank

_ADDRESS_FORMS = "use tcp://host:port (or tls://host:port, inproc://..., host:port)"


def local_cluster(workers: int, *, processes: bool = True) -> Any:
    """A Dask LocalCluster on loopback: `workers` single-threaded workers, BLAS limited.

    ``processes=False`` gives thread workers in this process (for a caller that
    cannot fork, like the Textual app; LAPACK releases the GIL).
    """
    from distributed import LocalCluster

    if not processes:  # in-process workers talk over inproc://, no network at all
        return LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=False, dashboard_address=None
        )
    return LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=logging.CRITICAL,
        env=dict(BLAS_ENV),
    )


def scheduler_problem(address: Any) -> str | None:
    """What is wrong with a scheduler address, or ``None`` when it has a Dask address's form.

    Accepted: ``PROTOCOL://host:port`` (protocols `SCHEDULER_PROTOCOLS`; an
    IPv6 host in brackets, ``tcp://[::1]:8786``), ``inproc://NAME`` and a bare
    ``host:port`` (tcp).  The port is 1-65535; no blanks or control
    characters anywhere.  Only the form is checked here, nothing is contacted.
    """
    if not isinstance(address, str):
        return f"must be text like tcp://host:port, got {type(address).__name__}"
    shown = repr(address if len(address) <= 80 else address[:77] + "...")
    if not address.strip():
        return f"is empty: {_ADDRESS_FORMS}"

    def bad(why: str) -> str:
        return f"{shown} is not a scheduler address ({why}): {_ADDRESS_FORMS}"

    if not address.isprintable() or any(c.isspace() for c in address):
        return bad("blank or control characters")
    protocol, separator, rest = address.partition("://")
    if not separator:
        protocol, rest = "tcp", address
    elif protocol not in SCHEDULER_PROTOCOLS:
        return bad(f"unknown protocol {protocol!r}; known: {', '.join(SCHEDULER_PROTOCOLS)}")
    if protocol == "inproc":
        return None if _INPROC.fullmatch(rest) else bad("inproc:// needs a name")
    if rest.startswith("["):
        close = rest.find("]")
        host = rest[1:close] if close > 0 else ""
        if close < 0 or not _IPV6.fullmatch(host) or not rest[close + 1 :].startswith(":"):
            return bad("an IPv6 host is [address]:port")
        port = rest[close + 2 :]
    else:
        host, colon, port = rest.rpartition(":")
        if not colon:
            return bad("no port")
        if not _HOST.fullmatch(host):
            return bad("no host" if not host else f"bad host {host!r}")
    if not _PORT.fullmatch(port) or not 1 <= int(port) <= 65535:
        return bad(f"the port must be a number 1-65535, got {port!r}")
    return None


def _host_port(address: str) -> tuple[str, int] | None:
    """Host and port of a well-formed TCP-based address (tcp, tls, ws, wss); else ``None``."""
    protocol, separator, rest = address.partition("://")
    if not separator:
        protocol, rest = "tcp", address
    if protocol not in ("tcp", "tls", "ws", "wss"):
        return None
    host, _, port = rest.rpartition(":")
    return host.strip("[]"), int(port)


def _probe(address: str) -> None:
    """Open and close a TCP connection to the scheduler: a refused one or a bad host fails at once.

    `distributed.Client` retries a refused connection until its timeout; this
    probe gives the cause (``Connection refused``, an unknown host) without
    the wait.  Only a host that does not answer takes `CONNECT_TIMEOUT`.
    """
    target = _host_port(address)
    if target is None:
        return
    try:
        with socket.create_connection(target, timeout=CONNECT_TIMEOUT):
            pass
    except OSError as exc:
        cause = exc.strerror or str(exc) or type(exc).__name__
        if isinstance(exc, TimeoutError):
            cause = f"no answer within {CONNECT_TIMEOUT:g} s"
        raise InputError(
            Problem(
                "scheduler",
                f"cannot connect to {address}: {cause} (is a Dask scheduler running there?)",
            )
        ) from None


def cores_note(workers: int, cores: int | None) -> str | None:
    """The note for a local cluster with more workers than cores (``None`` otherwise)."""
    if cores is None or workers <= cores:
        return None
    unit = "core" if cores == 1 else "cores"
    return f"{workers} workers on {cores} {unit}: each point runs slower; the study is not faster"


def alive_threads(client: Any) -> int:
    """Worker threads the scheduler has now; 0 when it cannot say (lost, closing)."""
    try:
        return int(sum(client.nthreads().values()))
    except Exception:
        return 0


def _check_configured_address(address: str | None, source: str = "DASK_SCHEDULER_ADDRESS") -> None:
    """`InputError` naming ``scheduler`` for a malformed address from the environment or config."""
    if address:
        problem = scheduler_problem(address)
        if problem:
            raise InputError(Problem("scheduler", f"{problem} (from {source})"))


def _ignore_sigint() -> None:
    """In a local worker: ctrl-c at the terminal is the study's to handle, not the worker's."""
    import signal

    with contextlib.suppress(ValueError):  # not the main thread
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def worker_info() -> dict[str, Any]:
    """What a worker reports before a study: engine version, BLAS settings, process."""
    return {
        "engine": engine_version(),
        "blas_env": {name: os.environ.get(name) for name in BLAS_ENV},
        "host": socket.gethostname(),
        "pid": os.getpid(),
    }


def _connect(
    workers: int | None,
    scheduler: str | None,
    client: Any,
    result: StudyResult,
    cancel: threading.Event | None = None,
) -> tuple[Any, contextlib.ExitStack]:
    """A Dask client (and what to close): given, remote or a new local cluster.

    A local cluster closed after `cancel` was set has its worker processes
    killed first: a graceful close waits for the running points (4 s measured
    with one point running), a killed worker's point is lost anyway.
    """
    import dask
    from distributed import Client

    stack = contextlib.ExitStack()
    if client is not None:
        result.scheduler = getattr(client.scheduler, "address", None)
        return client, stack
    address = (
        scheduler
        or os.environ.get("DASK_SCHEDULER_ADDRESS")
        or dask.config.get("scheduler-address", None)
    )
    if address and workers is None:
        if not scheduler:
            _check_configured_address(address, "DASK_SCHEDULER_ADDRESS or the Dask configuration")
        _probe(address)
        try:
            remote = Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except Exception as exc:  # OSError, TimeoutError, or a ValueError of the address
            raise InputError(
                Problem(
                    "scheduler",
                    f"cannot connect to {address}: {error_text(exc)} "
                    "(is a Dask scheduler running there?)",
                )
            ) from None
        stack.callback(remote.close)
        result.scheduler = address
        return remote, stack
    n = int(workers or os.cpu_count() or 1)
    note = cores_note(n, os.cpu_count())
    if note:
        result.notes.append(note)
    try:
        cluster = local_cluster(n)
        stack.callback(_close_cluster, cluster, cancel)
        local = Client(cluster, set_as_default=False)
        stack.callback(local.close)
    except BaseException:
        stack.close()
        raise
    with contextlib.suppress(Exception):
        local.run(_ignore_sigint)
    pids: dict[str, int] = {}
    with contextlib.suppress(Exception):
        pids = local.run(os.getpid)
    stack.callback(_kill_if_cancelled, pids, cancel)  # runs first: the stack is LIFO
    result.scheduler = cluster.scheduler_address
    return local, stack


#: How long (s) a cancelled study waits for its local cluster to close.
CANCEL_CLOSE = 0.5


def _close_cluster(cluster: Any, cancel: threading.Event | None) -> None:
    """Close a local cluster; after a cancel, give it `CANCEL_CLOSE` seconds only."""
    if cancel is None or not cancel.is_set():
        cluster.close()
        return
    # the workers are killed (_kill_if_cancelled): their nannies' wait is all that is left
    with contextlib.suppress(Exception):
        cluster.close(timeout=CANCEL_CLOSE)


def _kill_if_cancelled(pids: dict[str, int], cancel: threading.Event | None) -> None:
    """Kill this study's own local worker processes (by pid) when it was cancelled."""
    if cancel is None or not cancel.is_set():
        return
    import signal

    for pid in set(pids.values()):
        if pid != os.getpid():  # never this process (a threads cluster has none of its own)
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)


def _wait_for_workers(client: Any, cancel: threading.Event | None) -> None:
    """Wait up to `WORKER_WAIT` seconds for a scheduler to have a worker."""
    deadline = time.monotonic() + WORKER_WAIT
    while not client.nthreads():
        if cancel is not None and cancel.is_set():
            return
        if time.monotonic() > deadline:
            raise InputError(
                Problem(
                    "scheduler",
                    f"{client.scheduler.address} has no workers (waited {WORKER_WAIT:g} s); "
                    "start some with `dask worker ADDRESS --nthreads 1`",
                )
            )
        time.sleep(0.2)


def _check_workers(client: Any, result: StudyResult) -> None:
    """Workers must import this engine; different versions are noted."""
    try:
        info = client.run(worker_info)
    except Exception as exc:
        raise InputError(
            Problem(
                "scheduler",
                "the workers cannot run flaptui's engine (install flaptui, the same "
                f"version, on every worker): {error_text(exc)}",
            )
        ) from None
    result.workers = sum(client.nthreads().values()) if info else 0
    mine = engine_version()
    other = sorted({w["engine"] for w in info.values() if w.get("engine") != mine})
    if other:
        result.notes.append(
            f"workers run another engine version ({', '.join(other)}; here {mine}): "
            "install the same flaptui everywhere"
        )
    threaded = sorted(
        addr for addr, w in info.items() if w["blas_env"].get("OPENBLAS_NUM_THREADS") != "1"
    )
    if threaded:
        result.notes.append(
            f"{len(threaded)} worker(s) without OPENBLAS_NUM_THREADS=1; run_point limits "
            "OpenBLAS itself, but start workers with it set (docs/studies.md)"
        )
