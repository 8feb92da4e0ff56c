"""Ray, the optional scale-out engine (``pip install gatevision[ray]``): connect to a
cluster or start a local instance, and wait on tasks with a progress bar.

Every command that takes ``--ray [ADDRESS]`` goes through :func:`session`:

- no address (``--ray`` alone) or ``local``: start a Ray instance on this machine (no
  dashboard) and shut it down afterwards;
- ``auto``: join the cluster this machine is part of (``ray start --head`` / ``ray start
  --address=HEAD:6379`` ran before);
- ``HOST:PORT`` or ``ray://HOST:10001``: join that cluster.

Outputs are written by the workers straight into the run folder, so on several nodes that
folder must be on storage every node mounts at the same path (NFS, a cluster file system),
and every node needs the same gatevision installed (``pip install -e '.[ray]'``).
Nothing here imports torch, gymnasium or pybullet."""

from __future__ import annotations

import contextlib
import os
from typing import Iterable, Iterator

LOCAL = "local"


class RayUnavailableError(RuntimeError):
    """Ray is not installed (it is an optional extra)."""


class RayTasksFailed(RuntimeError):
    """Some Ray tasks failed after their retries (the finished ones are kept: rerun to resume)."""


def require_ray():
    try:
        import ray
    except ImportError:
        raise RayUnavailableError("--ray needs Ray, an optional extra: pip install 'gatevision[ray]'") from None
    return ray


@contextlib.contextmanager
def session(address: str | None = LOCAL, num_cpus: int | None = None) -> Iterator[object]:
    """Yield the ``ray`` module connected to ``address`` (see the module docstring). A
    Ray already initialised in this process is used as it is and left running; an instance
    started here is shut down on exit. ``num_cpus`` caps a local instance (default: all
    cores)."""
    ray = require_ray()
    if ray.is_initialized():
        yield ray
        return
    kw = dict(include_dashboard=False, log_to_driver=False)
    if address in (None, "", LOCAL):
        ray.init(num_cpus=num_cpus or os.cpu_count(), **kw)
    else:
        ray.init(address=address, **kw)
    try:
        yield ray
    finally:
        ray.shutdown()


def wait_all(ray, futures: Iterable, bar=None, weights: dict | None = None) -> tuple[list, list]:
    """Wait for every future; returns (results, errors) in completion order. ``errors`` holds
    ``(future, exception)`` for tasks that failed after Ray's retries; the other tasks keep
    running. ``bar`` (a tqdm) advances by ``weights[future]`` (default 1) per finished task."""
    pending = list(futures)
    results, errors = [], []
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        for ref in done:
            try:
                results.append(ray.get(ref))
            except Exception as exc:  # noqa: BLE001  (reported to the caller, not hidden)
                errors.append((ref, exc))
            if bar is not None:
                bar.update((weights or {}).get(ref, 1))
    return results, errors


def check_retries(retries) -> None:
    """A task's retry count (``--ray-retries``) is a count: Ray reads -1 as "retry for ever"."""
    if not isinstance(retries, int) or retries < 0:
        raise ValueError(f"ray_retries (--ray-retries) must be an integer >= 0, got {retries!r}")


def add_argument(parser, what: str) -> None:
    """The ``--ray [ADDRESS]`` flag, the same on every command."""
    parser.add_argument("--ray", nargs="?", const=LOCAL, default=None, metavar="ADDRESS",
                        help=f"{what} on Ray: no value or 'local' starts a local instance, 'auto' joins this "
                             "machine's cluster, HOST:PORT or ray://HOST:10001 joins that one (needs the [ray] extra)")
