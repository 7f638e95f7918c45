"""Where jobs run: a local pool of worker processes, or Ray tasks on a cluster.

A backend takes jobs with `submit` and reports, through `poll`, events `("started", key,
time)` and `("finished", key, result)`; the driver alone touches the manifest and the view.
"""

from __future__ import annotations

import contextlib
import os
import queue
import signal
import socket
import subprocess
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from maple_cli.sweep.job import Job, as_dict, execute

Event = tuple[str, str, Any]


class BackendError(RuntimeError):
    """The backend cannot run the grid (no cluster at the address, no GPU for cuda runs)."""


class LocalBackend:
    """N workers; each keeps one `maple run` child process going at a time.

    The runs are the worker processes; threads only wait on them, so nothing heavy is
    shared and a crashed run cannot take the pool down.
    """

    name = "local"
    gpus = 0.0
    """Local runs share whatever GPU they see; nothing is reserved."""

    def __init__(self, workers: int):
        self.workers = workers
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="sweep")
        self._events: queue.Queue[Event] = queue.Queue()
        self._procs: dict[str, subprocess.Popen] = {}
        self._cancelled = False

    def _work(self, job: Job) -> None:
        if self._cancelled:
            return
        self._events.put(("started", job.key, time.time()))
        try:
            result = execute(job, on_spawn=lambda p: self._procs.__setitem__(job.key, p))
        except Exception as exc:  # a worker bug must still report the run, not hang the sweep
            result = {
                "key": job.key,
                "state": "failed",
                "error": f"sweep worker: {exc!r}",
                "finished": time.time(),
                "returncode": None,
            }
        self._procs.pop(job.key, None)
        self._events.put(("finished", job.key, result))

    def submit(self, job: Job, *, num_cpus: float, num_gpus: float) -> None:
        self._pool.submit(self._work, job)

    def poll(self, timeout: float) -> list[Event]:
        events: list[Event] = []
        try:
            events.append(self._events.get(timeout=timeout))
            while True:
                events.append(self._events.get_nowait())
        except queue.Empty:
            pass
        return events

    def cancel(self) -> None:
        """Stop queued jobs; SIGINT the running ones (the runner checkpoints, then exits)."""
        self._cancelled = True
        for proc in list(self._procs.values()):
            with contextlib.suppress(OSError):
                proc.send_signal(signal.SIGINT)

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


def _check_reachable(address: str) -> None:
    """Fail fast on a host:port nobody listens on (ray.init would retry for minutes)."""
    host, sep, port = address.rpartition(":")
    if address == "auto" or "://" in address or not sep or not port.isdigit():
        return
    try:
        socket.create_connection((host, int(port)), timeout=5).close()
    except OSError as exc:
        raise BackendError(
            f"--address {address}: no Ray cluster answers there ({exc}); start one with "
            f"`ray start --head` or fix the address"
        ) from None


RAY_INSTALL = "pip install 'maple-cli[ray]'"
"""How to add Ray, the optional dependency of `--backend ray`."""


def import_ray() -> Any:
    """The ray module; BackendError saying how to install it when it is missing."""
    try:
        import ray
    except ModuleNotFoundError as exc:
        if exc.name != "ray":
            raise
        raise BackendError(
            f"--backend ray needs Ray, which is not installed: {RAY_INSTALL} (or `pip install "
            f"'ray[default]>=2.9'`), or run on this machine with --backend local"
        ) from None
    return ray


def _ray_execute(job: dict[str, Any]) -> dict[str, Any]:
    return execute(job)


class RayBackend:
    """Each job a Ray task holding its CPUs (and GPU) while its `maple run` child runs.

    With an address (`auto` or host:port) it joins that cluster; without one it starts a
    local Ray with `num_cpus` CPUs and shuts it down at the end. A task's run folder and log
    are written on the node that runs it: the runs folder must be on a filesystem shared
    by the nodes at the same path (see docs/sweeps.md).
    """

    name = "ray"

    def __init__(self, address: str | None, num_cpus: int | None):
        ray = import_ray()
        self.ray = ray
        kwargs: dict[str, Any] = {
            "include_dashboard": False,
            "log_to_driver": False,
            "configure_logging": True,
            "logging_level": "warning",
        }
        if address:
            _check_reachable(address)
        try:
            if address:
                ray.init(address=address, **kwargs)
            else:
                ray.init(num_cpus=num_cpus or os.cpu_count(), **kwargs)
        except Exception as exc:  # ConnectionError, timeouts, bad addresses: one line
            where = (
                f"--address {address}: cannot join a Ray cluster"
                if address
                else ("cannot start a local Ray")
            )
            raise BackendError(f"{where} ({str(exc).splitlines()[0]})") from None
        self.gpus = float(ray.cluster_resources().get("GPU", 0))
        self._remote = ray.remote(max_retries=0)(_ray_execute)
        self._refs: dict[Any, Job] = {}
        self._seen_start: set[str] = set()
        self._submitted: dict[str, float] = {}

    def submit(self, job: Job, *, num_cpus: float, num_gpus: float) -> None:
        ref = self._remote.options(num_cpus=num_cpus, num_gpus=num_gpus, name=job.key).remote(
            as_dict(job)
        )
        self._refs[ref] = job
        self._submitted[job.key] = time.time()

    def _started(self) -> list[Event]:
        """A queued task has started once its log appears (shared filesystem)."""
        events: list[Event] = []
        for job in self._refs.values():
            if job.key in self._seen_start:
                continue
            try:
                mtime = Path(job.log).stat().st_mtime
            except OSError:
                continue
            if mtime >= self._submitted[job.key] - 1:
                self._seen_start.add(job.key)
                events.append(("started", job.key, mtime))
        return events

    def poll(self, timeout: float) -> list[Event]:
        events = self._started()
        if not self._refs:
            time.sleep(timeout)
            return events
        ready, _ = self.ray.wait(list(self._refs), num_returns=len(self._refs), timeout=timeout)
        for ref in ready:
            job = self._refs.pop(ref)
            try:
                result = self.ray.get(ref)
            except Exception as exc:  # the task died (node lost, worker killed)
                result = {
                    "key": job.key,
                    "state": "failed",
                    "finished": time.time(),
                    "returncode": None,
                    "error": f"ray task failed: {exc}".splitlines()[0],
                }
            if job.key not in self._seen_start:
                events.append(("started", job.key, result.get("started", time.time())))
            events.append(("finished", job.key, result))
        return events

    def cancel(self) -> None:
        for ref in list(self._refs):
            self.ray.cancel(ref, force=True)

    def close(self) -> None:
        self.ray.shutdown()
