"""Ray for campaigns: a local instance by default (loopback only), a cluster by ``--address``.

A local instance uses ``workers`` CPUs, no dashboard unless asked, keeps the workers' output
out of the terminal and binds its servers to 127.0.0.1. A cluster address is probed with a
short TCP connect first, so an unreachable one is refused in one line before anything runs
(``ray.init`` itself would wait and retry for a long time).
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import socket
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from orbitscan.app.campaign.tasks import THREAD_ENV

__all__ = [
    "RayAddress",
    "RaySession",
    "check_client_support",
    "parse_address",
    "probe_address",
    "ray_session",
]

_HOST = re.compile(r"[A-Za-z0-9](?:[A-Za-z0-9-]{0,62})(?:\.[A-Za-z0-9-]{1,63})*")
ADDRESS_HELP = "ray://HOST:PORT (Ray Client, port 10001) or HOST:PORT (the head's GCS, 6379)"


@dataclass(frozen=True, kw_only=True, slots=True)
class RayAddress:
    """A Ray cluster's address: Ray Client (``ray://``) or the head node's GCS."""

    client: bool
    host: str
    port: int

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{'ray://' if self.client else ''}{host}:{self.port}"


@dataclass(frozen=True, kw_only=True, slots=True)
class RaySession:
    """The Ray instance a campaign runs on."""

    cluster: bool  # connected to an existing cluster (not a local instance of our own)
    cpus: int  # CPUs Ray can give tasks
    dashboard_url: str | None = None


def parse_address(text: str) -> RayAddress:
    """``ray://HOST:PORT`` or ``HOST:PORT`` (HOST a name, an IPv4 or a bracketed IPv6).

    >>> parse_address("ray://head.example:10001").url
    'ray://head.example:10001'
    >>> parse_address("10.0.0.5:6379").client
    False
    """
    raw = text.strip()
    client = raw.startswith("ray://")
    rest = raw[len("ray://") :] if client else raw
    m = re.fullmatch(r"\[([0-9A-Fa-f:.]+)\]:(\d{1,5})|([^:\s\[\]]+):(\d{1,5})", rest)
    shown = raw[:80].encode("unicode_escape").decode("ascii")
    if m is None:
        raise ValueError(f"--address {shown} is not a Ray address; accepted: {ADDRESS_HELP}")
    host = m.group(1) or m.group(3)
    port = int(m.group(2) or m.group(4))
    if not 1 <= port <= 65535 or (m.group(3) and not _HOST.fullmatch(host)):
        raise ValueError(f"--address {shown} is not a Ray address; accepted: {ADDRESS_HELP}")
    return RayAddress(client=client, host=host, port=port)


def probe_address(address: RayAddress, *, timeout_s: float = 3.0) -> None:
    """Refuse (ValueError, one line) an address where nothing accepts a TCP connection."""
    try:
        with socket.create_connection((address.host, address.port), timeout=timeout_s):
            pass
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
        raise ValueError(
            f"--address {address.url}: nothing answers there ({why}, {timeout_s:g} s); "
            f"accepted: a running Ray cluster, {ADDRESS_HELP}"
        ) from exc


def check_client_support(address: RayAddress) -> None:
    """Ray Client (``ray://``) needs ``ray[client]`` (grpcio) beside the minimal Ray."""
    if not address.client:
        return
    from ray._private.utils import get_ray_client_dependency_error

    missing = get_ray_client_dependency_error()
    if missing is not None:
        raise ValueError(
            f"--address {address.url}: Ray Client is not installed ({missing}); accepted: "
            "pip install 'ray[client]', or the head's HOST:PORT (its GCS, 6379)"
        )


def _import_ray_local() -> Any:
    """Import Ray so that a local instance binds to loopback only.

    Ray binds its servers to the node's IP, which it takes to be the host's external address
    unless clusters are switched off (its ``ENABLE_RAY_CLUSTER``, read from this environment
    variable when Ray is first imported): then the node IP is 127.0.0.1.
    """
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
    import ray
    from ray._private import ray_constants

    ray_constants.ENABLE_RAY_CLUSTER = False  # Ray imported earlier in this process
    return ray


@contextlib.contextmanager
def ray_session(
    *, workers: int | None = None, address: str | None = None, dashboard: bool = False
) -> Iterator[RaySession]:
    """Ray for one campaign: an instance already started in this process is used as it is
    (and left running), else a local one with ``workers`` CPUs or the cluster at ``address``
    (probed first); what this function started it shuts down."""
    if "ray" in sys.modules and sys.modules["ray"].is_initialized():
        ray = sys.modules["ray"]
        yield RaySession(cluster=False, cpus=int(ray.cluster_resources().get("CPU", 1)))
        return
    env = {"env_vars": dict(THREAD_ENV)}
    quiet = dict(log_to_driver=False, logging_level=logging.WARNING)
    if address is not None:
        target = parse_address(address)
        probe_address(target)
        check_client_support(target)
        if target.host in ("localhost", "::1") or target.host.startswith("127."):
            ray = _import_ray_local()  # a cluster on this machine's loopback: join it there
        else:
            os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
            import ray

        ctx = ray.init(address=target.url, runtime_env=env, **quiet)
        url = getattr(ctx, "dashboard_url", None) or None
        session = RaySession(
            cluster=True,
            cpus=int(ray.cluster_resources().get("CPU", 1)),
            dashboard_url=f"http://{url}" if url and "://" not in url else url,
        )
    else:
        ray = _import_ray_local()
        cpus = workers if workers is not None else (os.cpu_count() or 1)
        if dashboard:
            missing = ray._private.utils.get_dashboard_dependency_error()
            if missing:
                raise ValueError(
                    f"--dashboard: Ray's dashboard is not installed ({missing}); accepted: "
                    "pip install 'ray[default]', or no --dashboard"
                )
        ctx = ray.init(
            num_cpus=cpus,
            include_dashboard=dashboard,
            object_store_memory=256 * 2**20,  # rows and jobs are small
            runtime_env=env,
            **quiet,
        )
        url = getattr(ctx, "dashboard_url", None) if dashboard else None
        session = RaySession(
            cluster=False, cpus=cpus, dashboard_url=f"http://{url}" if url else None
        )
    try:
        yield session
    finally:
        ray.shutdown()
