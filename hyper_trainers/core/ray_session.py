"""Starting or joining Ray, shared by the Ray evaluator and ``hyper-train study --ray``.

Ray is optional (the ``ray`` extra) and imported only here, when asked for. Joining a cluster
is checked first with a bounded TCP connect, and ``ray.init`` then gets one attempt at the
cluster instead of twenty, because it keeps retrying an address that does not answer for many
minutes. :func:`check_shared_folder` proves that every node's workers
see a folder the driver writes to, which a study needs for its run folders.
"""

from __future__ import annotations

import contextlib
import os
import socket
import uuid
import warnings
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

RAY_EXTRA = 'pip install "vivae-hyper[ray]"'
#: seconds to wait for a Ray address to accept a connection, and for the storage probe
CONNECT_TIMEOUT_S = 10.0
PROBE_TIMEOUT_S = 120.0
#: how many times ``ray.init`` tries a cluster's GCS (each try waits about 40 s; Ray's own
#: default, 20 tries, waits for many minutes on an address that accepts but does not answer)
_GCS_ATTEMPTS = "RAY_gcs_server_port_wait_time_s"


class RaySessionError(ValueError):
    """Ray is missing, its address does not answer, or its nodes do not share a folder."""


def import_ray(purpose: str) -> ModuleType:
    """The ``ray`` module, or a one-line error saying ``purpose`` needs the ``ray`` extra."""
    try:
        import ray
    except ImportError:
        raise RaySessionError(f"{purpose} needs Ray: {RAY_EXTRA}") from None
    return ray


def _host_port(ray: ModuleType, address: str) -> tuple[str, int] | None:
    """Where ``address`` points (``auto`` read as Ray reads it); None if that cannot be told."""
    if address == "auto":
        try:
            from ray._private.services import canonicalize_bootstrap_address

            address = canonicalize_bootstrap_address(address) or ""
        except Exception:  # no cluster recorded (ray.init says so) or Ray's internals moved
            return None
    address = address.removeprefix("ray://")
    host, _, port = address.rpartition(":")
    if not host or not port.isdigit():
        return None
    return host.strip("[]"), int(port)


def check_address(ray: ModuleType, address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Refuse, within ``timeout`` seconds, a Ray address that does not accept connections."""
    where = _host_port(ray, address)
    if where is None:
        return
    try:
        with socket.create_connection(where, timeout=timeout):
            pass
    except OSError as error:
        reason = "timed out" if isinstance(error, TimeoutError) else error.strerror or str(error)
        raise RaySessionError(
            f"Ray at '{address}' does not answer ({where[0]}:{where[1]}: {reason} within "
            f"{timeout:g} s); start it with 'ray start --head' or check --ray-address"
        ) from None


@contextlib.contextmanager
def _environment(name: str, value: str) -> Iterator[None]:
    """``name=value`` in the environment for the block, unless the user set it already."""
    if name in os.environ:
        yield
        return
    os.environ[name] = value
    try:
        yield
    finally:
        os.environ.pop(name, None)


def start_ray(address: str | None, num_cpus: int | None, purpose: str = "Ray") -> bool:
    """Join the cluster at ``address`` or start a local Ray with ``num_cpus`` CPUs.

    A Ray already initialised in this process (a notebook, a test) is reused. Returns True if
    this call started the session, so the caller is the one to ``ray.shutdown()`` it.
    """
    ray = import_ray(purpose)
    if ray.is_initialized():
        return False
    if address:
        check_address(ray, address)
        try:
            with _environment(_GCS_ATTEMPTS, "1"), warnings.catch_warnings():
                warnings.simplefilter("ignore")  # Ray Client warns before it raises
                ray.init(address=address, log_to_driver=False)
        except (ConnectionError, RuntimeError) as error:
            first = str(error).strip().splitlines()[0]
            raise RaySessionError(f"cannot join Ray at '{address}': {first}") from None
    else:
        ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
    return True


def _probe(folder: str, name: str, token: str) -> tuple[str, str]:
    """On one node: read the driver's probe file, answer with one of ours; (answer, problem)."""
    try:
        seen = (Path(folder) / name).read_text(encoding="utf-8")
    except OSError as error:
        return "", f"cannot read a file the driver wrote there ({error.strerror or error})"
    if seen != token:
        return "", "reads another file at that path"
    answer = f"{name}-{uuid.uuid4().hex}"
    try:
        (Path(folder) / answer).write_text(token, encoding="utf-8")
    except OSError as error:
        return "", f"cannot write there ({error.strerror or error})"
    return answer, ""


def check_shared_folder(folder: Path, timeout: float = PROBE_TIMEOUT_S) -> int:
    """Refuse a ``folder`` that some live Ray node cannot read and write; returns the nodes.

    The driver writes a probe file; a tiny task pinned to each node reads it and writes its
    own, which the driver reads back. Nodes that join later are not checked.
    """
    ray = import_ray("a shared-folder check")
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    folder = folder.resolve()
    name, token = f".ray-probe-{uuid.uuid4().hex}", uuid.uuid4().hex
    try:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text(token, encoding="utf-8")
    except OSError as error:
        raise RaySessionError(f"cannot write to '{folder}': {error.strerror}") from None
    task = ray.remote(num_cpus=0, max_retries=0)(_probe)
    nodes = [n for n in ray.nodes() if n.get("Alive")]
    refs = {
        task.options(
            scheduling_strategy=NodeAffinitySchedulingStrategy(n["NodeID"], soft=False)
        ).remote(str(folder), name, token): n
        for n in nodes
    }
    try:
        ready, _ = ray.wait(list(refs), num_returns=len(refs), timeout=timeout)
        for ref, node in refs.items():
            try:
                answer, problem = ray.get(ref) if ref in ready else ("", "does not answer")
            except ray.exceptions.RayError as error:  # e.g. the node cannot import this package
                answer, problem = "", f"fails: {str(error).strip().splitlines()[0]}"
            if answer and _read(folder / answer) != token:
                problem = "writes a file the driver does not see"
            if problem:
                where = node.get("NodeManagerAddress") or node["NodeID"]
                raise RaySessionError(
                    f"folder '{folder}' is not shared with Ray node {where}: it {problem}; "
                    "put it on storage every node mounts at the same path"
                )
    finally:
        for path in folder.glob(f"{name}*"):
            path.unlink(missing_ok=True)
    return len(nodes)


def _read(path: Path) -> str | None:
    try:
        return path.read_text(encoding="utf-8")
    except OSError:
        return None


__all__ = [
    "CONNECT_TIMEOUT_S",
    "RAY_EXTRA",
    "RaySessionError",
    "check_address",
    "check_shared_folder",
    "import_ray",
    "start_ray",
]
