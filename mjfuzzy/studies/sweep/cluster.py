"""Where a sweep runs on Dask, checked before Dask is used: ``--workers``, ``--scheduler``
and the ``DASK_*`` settings, each fault one line naming what to change.

* ``--workers N``: 1 to :data:`WORKERS_PER_CPU` x the CPUs this process may use (more
  one-thread processes than that only contend for the CPUs and memory);
* ``--scheduler ADDRESS``: ``[tcp://]HOST:PORT`` (or ``tls://``, ``ws://``, ``wss://``);
  the address is connected to with a limit of :data:`CONNECT_TIMEOUT` seconds, and on
  ``tcp://`` the first bytes must be a Dask handshake (an HTTP server, or anything else
  that is not a scheduler, is refused before Dask reads its answer as a message length);
* ``DASK_*`` environment variables: each value is checked against the type of Dask's own
  default for that key (a number, a duration, a size, a folder), and a cluster that
  still fails to start names the variables set.
"""

from __future__ import annotations

import contextlib
import importlib
import logging
import os
import signal
import socket
import struct
import threading
import warnings

from ...errors import ClusterError, ConfigError

__all__ = ["check_workers", "max_workers", "check_scheduler", "check_dask_env", "client",
           "WORKERS_PER_CPU", "CONNECT_TIMEOUT"]

#: ``--workers`` is at most this many times the CPUs this process may use.
WORKERS_PER_CPU = 4
#: Seconds ``--scheduler``'s address has to accept a connection (and, on tcp://, to send
#: its handshake).
CONNECT_TIMEOUT = 5.0
_SCHEMES = ("tcp", "tls", "ws", "wss")
#: Not settings: paths of Dask's own config files, and what it passes to its children.
_NOT_SETTINGS = {"DASK_CONFIG", "DASK_ROOT_CONFIG", "DASK_INTERNAL_INHERIT_CONFIG"}
_FRACTIONS = {"target", "spill", "pause", "terminate"}


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0)) or 1
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def max_workers() -> int:
    """The most ``--workers`` accepted here: :data:`WORKERS_PER_CPU` x the CPUs."""
    return WORKERS_PER_CPU * _cpus()


def check_workers(value) -> int | None:
    """``--workers`` as a number (None: not given), or a one-line ConfigError."""
    if value is None:
        return None
    top = max_workers()
    try:
        n = int(str(value).strip()) if not isinstance(value, bool) else None
    except ValueError:
        n = None
    if n is None or not 1 <= n <= top:
        raise ConfigError(f"--workers must be a whole number from 1 to {top} "
                          f"({WORKERS_PER_CPU} x the {_cpus()} CPUs here); got {value!r}")
    return n


def _address(address: str) -> tuple[str, str, int]:
    """``(scheme, host, port)`` of a scheduler address, or a one-line ConfigError."""
    text = str(address).strip()
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    bad = ConfigError(f"cannot reach the Dask scheduler at --scheduler {address!r}: not a "
                      "scheduler address; give tcp://HOST:PORT, e.g. tcp://10.0.0.5:8786 "
                      "(the address 'dask scheduler' prints)")
    if scheme not in _SCHEMES:
        raise bad
    rest = rest.rstrip("/")
    if rest.startswith("["):  # [IPv6]:port
        host, _, tail = rest[1:].partition("]")
        port = tail[1:] if tail.startswith(":") else ""
    else:
        host, _, port = rest.rpartition(":")
    if not host or any(c in host for c in "/[]@ ") or ":" in host and not rest.startswith("[") \
            or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise bad
    return scheme, host, int(port)


def _recv(sock, n: int) -> bytes:
    data = b""
    while len(data) < n:
        got = sock.recv(n - len(data))
        if not got:
            break
        data += got
    return data


def check_scheduler(address: str, timeout: float = CONNECT_TIMEOUT) -> None:
    """Refuse (one line naming ``--scheduler``) an address that is malformed, that does
    not accept a connection within ``timeout`` seconds, or (``tcp://``) that answers
    without a Dask scheduler's handshake."""
    scheme, host, port = _address(address)
    where = f"cannot reach the Dask scheduler at --scheduler {address}"
    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except TimeoutError:
        raise ConfigError(f"{where}: no answer from {host}:{port} within {timeout:g} s; "
                          "check the address and that the scheduler runs and is reachable "
                          "from here") from None
    except socket.gaierror as exc:
        raise ConfigError(f"{where}: unknown host {host!r} ({exc.strerror}); check the "
                          "address") from None
    except OSError as exc:
        raise ConfigError(f"{where}: cannot connect to {host}:{port} "
                          f"({exc.strerror or exc}); start the scheduler ('dask scheduler') "
                          "or give its address") from None
    with sock:
        if scheme != "tcp":  # TLS and websockets: their handshake is theirs
            return
        not_dask = (f"--scheduler {address}: {host}:{port} answers but is not a Dask "
                    "scheduler ({}); give the address 'dask scheduler' prints")
        try:
            sock.settimeout(timeout)
            head = _recv(sock, 8)
            size = struct.unpack("<Q", head)[0] if len(head) == 8 else 0
            body = _recv(sock, size) if 0 < size <= 1 << 16 else b""
        except TimeoutError:
            raise ConfigError(not_dask.format(f"it sent no handshake within {timeout:g} s: "
                                              "an HTTP server, or another service")) from None
        except OSError as exc:
            raise ConfigError(not_dask.format(exc.strerror or exc)) from None
        if head.startswith(b"HTTP"):
            raise ConfigError(not_dask.format("an HTTP server"))
        if b"compression" not in body:
            raise ConfigError(not_dask.format("its first bytes are no Dask handshake"))


def _lookup(tree, parts):
    """The default at ``parts`` of Dask's config (``_`` and ``-`` alike), or KeyError."""
    for part in parts:
        if not isinstance(tree, dict):
            raise KeyError(part)
        names = {k.replace("_", "-"): k for k in tree}
        tree = tree[names[part.replace("_", "-")]]
    return tree


def _bad_value(parts, value, default) -> str | None:
    """What is wrong with ``value`` for a key whose default is ``default`` (None: fine)."""
    # deferred: dask's parsers, only where DASK_* variables are set
    from dask.utils import parse_bytes, parse_timedelta

    last = parts[-1].replace("_", "-")
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if last in ("temporary-directory", "local-directory"):
        if value is None:
            return None
        path = os.path.abspath(str(value))
        if os.path.exists(path) and not os.path.isdir(path):
            return f"{path} is not a folder; give a folder"
        first = path  # the folder itself, or its nearest existing ancestor (Dask makes it)
        while not os.path.exists(first):
            first = os.path.dirname(first)
        if not os.path.isdir(first):
            return f"{first} is a file, so {path} cannot be made; give a folder"
        if not os.access(first, os.W_OK | os.X_OK):
            return f"cannot write in {first}; give a writable folder"
        return None
    if isinstance(default, bool):
        return None if isinstance(value, bool) else "needs True or False"
    if isinstance(default, (int, float)):
        if last in _FRACTIONS and value is False:
            return None
        if isinstance(value, str):
            try:
                value = float(value)
                number = True
            except ValueError:
                pass
        if not number:
            return f"needs a number (Dask's default: {default})"
        if last in _FRACTIONS and not 0 <= value <= 1:
            return "needs a fraction from 0 to 1 of the memory limit, or False"
        return None
    if isinstance(default, str) and number is False and isinstance(value, str):
        for parse, what in ((parse_timedelta, "a duration such as '30s'"),
                            (parse_bytes, "a size such as '100MiB'")):
            try:
                parse(default)
            except (ValueError, TypeError, KeyError):
                continue
            try:
                parse(value)
            except (ValueError, TypeError, KeyError):
                return f"needs {what} (Dask's default: {default!r})"
            return None
    return None


def check_dask_env(environ=None, cluster: bool = True) -> list[str]:
    """Refuse a ``DASK_*`` variable whose value Dask cannot use, in one line naming it;
    return the names of those set (for :func:`client`'s message if the cluster still
    fails). ``cluster`` False (a sweep in-process, ``sweep-report``: xarray imports Dask's
    config, not ``distributed``): only that Dask's config files can be read."""
    env = os.environ if environ is None else environ
    names = sorted(n for n in env if n.startswith("DASK_") and n not in _NOT_SETTINGS)
    config_files = [n for n in ("DASK_CONFIG", "DASK_ROOT_CONFIG") if n in env]
    if not cluster and not config_files:
        return names
    try:
        # deferred: Dask, only for sweeps; distributed's defaults with it for a cluster
        import dask.config

        if cluster:  # deferred: distributed: ~1 s, only for a cluster; registers its defaults
            import distributed  # noqa: F401
    except Exception as exc:  # noqa: BLE001 - a config file Dask cannot read
        text = " ".join(str(exc).split())[:160]
        named = ", ".join(config_files or names) or "its configuration"
        raise ConfigError(f"Dask cannot read its configuration ({type(exc).__name__}: "
                          f"{text}); fix or unset {named}") from None
    if not cluster:
        return names
    defaults = dask.config.merge(*dask.config.defaults)
    for name in names:
        parts = name[5:].lower().split("__")
        try:
            default = _lookup(defaults, parts)
        except KeyError:
            continue  # a key Dask does not have: it ignores it
        value = dask.config.interpret_value(env[name])
        why = _bad_value(parts, value, default)
        if why:
            raise ConfigError(f"the environment variable {name}={env[name]!r}: {why} (or "
                              f"unset it: unset {name})")
    return names + config_files


def _failed(exc: BaseException, names: list[str]) -> ClusterError:
    cause = exc
    while cause.__cause__ is not None:  # RuntimeError("Cluster failed to start") from ...
        cause = cause.__cause__
    text = " ".join(str(cause).split())[:200]
    hint = (f"; check the Dask settings in the environment ({', '.join(names)})" if names
            else "")
    return ClusterError(f"the local Dask cluster did not start ({type(cause).__name__}: "
                        f"{text}){hint}")


@contextlib.contextmanager
def client(workers, scheduler):
    """None (in-process), a client of a new LocalCluster of ``workers`` one-thread
    processes, or a client of the cluster at ``scheduler`` (left running)."""
    if workers is None and scheduler is None:
        yield None
        return
    if scheduler is not None:
        check_scheduler(scheduler)  # before Dask: a wrong address is one line, at once
    names = check_dask_env()
    try:
        # deferred: dask.distributed: ~1 s to import, only for sweeps
        from dask.distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover - a dependency
        raise ConfigError("--workers/--scheduler need dask[distributed]: pip install "
                          "'dask[distributed]'") from None
    if scheduler is not None:
        # What --scheduler guarantees: the cells run on that cluster's workers; each stored
        # cell is written by this process as its result arrives, so a lost worker costs at
        # most its running cells (Dask reruns them elsewhere) and a lost scheduler ends the
        # sweep with one line, its stored cells kept for a rerun to resume.
        with _quiet_dask():
            try:
                c = Client(scheduler, timeout="10s")
            except Exception as exc:  # noqa: BLE001 - whatever Dask raised: one line
                text = " ".join(str(exc).split())[:200]
                raise ConfigError(f"--scheduler {scheduler}: cannot use the Dask scheduler "
                                  f"there ({type(exc).__name__}: {text})") from None
            with c:  # a lost scheduler: one line (from the sweep), not 40
                yield c
        return
    # The workers ignore SIGINT (an ignored signal stays ignored across the exec that
    # starts them): a Ctrl-C at the terminal reaches the whole process group, and only this
    # process should answer it, with one line. A worker the nanny restarts (after a crash)
    # is started from this process later: the plugin makes it ignore SIGINT too.
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    with _quiet_dask():
        try:
            # silence_logs reaches the worker processes: a worker whose heartbeat fails
            # while the cluster closes (after Ctrl-C, a lost scheduler) logs an ERROR there
            with warnings.catch_warnings():  # its HTTP server's port taken: said by Dask
                warnings.filterwarnings("ignore", message="Port .* is already in use")
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                       processes=True, dashboard_address=None,
                                       silence_logs=logging.CRITICAL)
        except Exception as exc:  # noqa: BLE001 - a bad setting Dask found: one line
            raise _failed(exc, names) from None
        finally:
            if main:
                signal.signal(signal.SIGINT, previous)
        with cluster, Client(cluster) as c:
            c.register_plugin(_ignore_interrupt())
            yield c


def _ignore_interrupt():
    """The worker plugin that makes workers ignore SIGINT
    (:class:`~.worker_plugin.IgnoreInterrupt`). Its module subclasses distributed's base
    class at import, so it is imported only here, once distributed is (by name: a
    module-level class that workers unpickle by reference; made inside a function, the
    class broke the restart of a worker)."""
    # deferred: the plugin's module imports distributed, only for --workers
    module = importlib.import_module(f"{__package__}.worker_plugin")
    return module.IgnoreInterrupt()


@contextlib.contextmanager
def _quiet_dask():
    """Silence distributed's loggers while a sweep holds a client: a lost scheduler, a
    killed worker or a Ctrl-C makes it log reconnect and cancelled-task tracebacks that
    say nothing the sweep's own one-line message does not (cell errors reach the sweep
    through the futures, not the logs). Restored afterwards."""
    names = [n for n in logging.root.manager.loggerDict  # children may set their own
             if n.split(".")[0] in ("distributed", "tornado", "asyncio")]
    names += ["distributed", "tornado", "asyncio"]
    levels = {n: logging.getLogger(n).level for n in names}
    for n in names:
        logging.getLogger(n).setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for n, level in levels.items():
            logging.getLogger(n).setLevel(level)
