"""Processes the fault tests start, break and stop: a Redis server, a TCP proxy in front of
PostgreSQL, Celery workers and a gunicorn web server.

Everything listens on the loopback, on ports picked free at start, and is stopped by the pid
this module started; nothing here touches a server it did not start. The proxy runs in
threads of the test process: cutting it closes every connection it carries and refuses new
ones, which is what a database that went away looks like to its clients.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from .conftest import ROOT, Worker


def client_module():
    """``scripts/ujiweb_client.py``, the bulk client, imported as a module."""
    path = ROOT / "scripts" / "ujiweb_client.py"
    spec = importlib.util.spec_from_file_location("ujiweb_client", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("ujiweb_client", module)  # its dataclasses look themselves up there
    spec.loader.exec_module(module)
    return module


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_until_listening(port: int, *, timeout: float, what: str, proc=None) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            raise RuntimeError(f"{what} exited with status {proc.returncode}")
        with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), 0.2):
            return
        time.sleep(0.05)
    raise RuntimeError(f"{what} did not listen on port {port} within {timeout:g} s")


def children_of(pid: int) -> list[int]:
    """The child processes of ``pid`` (Linux: read from /proc)."""
    found: list[int] = []
    with contextlib.suppress(FileNotFoundError):
        for task in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{task}/children") as f:
                found += [int(p) for p in f.read().split()]
    return found


class RedisServer:
    """A redis-server of our own, append-only like the production one, that we may kill."""

    def __init__(self, directory: Path):
        self.directory = directory
        self.port = free_port()
        self.proc: subprocess.Popen | None = None

    @property
    def url(self) -> str:
        return f"redis://127.0.0.1:{self.port}/0"

    def start(self) -> RedisServer:
        self.directory.mkdir(parents=True, exist_ok=True)
        cmd = ["redis-server", "--port", str(self.port), "--bind", "127.0.0.1",
               "--dir", str(self.directory), "--appendonly", "yes", "--save", "",
               "--daemonize", "no", "--logfile", str(self.directory / "redis.log")]  # fmt: skip
        self.proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wait_until_listening(self.port, timeout=20, what="redis-server", proc=self.proc)
        return self

    def kill(self) -> None:
        """SIGKILL: no chance to save anything beyond what the append-only file holds."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait()

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.kill()


class TcpProxy:
    """Forwards a loopback port to ``target``; :meth:`cut` makes the target unreachable."""

    def __init__(self, target: tuple[str, int]):
        self.target = target
        self._listener = socket.socket()
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._listener.bind(("127.0.0.1", 0))
        self._listener.listen(256)
        self.port = self._listener.getsockname()[1]
        self._up = threading.Event()
        self._up.set()
        self._closed = False
        self._lock = threading.Lock()
        self._pairs: set[tuple[socket.socket, socket.socket]] = set()
        self.connections = 0
        threading.Thread(target=self._accept, name="proxy-accept", daemon=True).start()

    def _accept(self) -> None:
        while not self._closed:
            try:
                client, _ = self._listener.accept()
            except OSError:
                return
            if not self._up.is_set():
                client.close()  # the client sees the server close the connection at once
                continue
            try:
                upstream = socket.create_connection(self.target, timeout=5)
            except OSError:
                client.close()
                continue
            upstream.settimeout(None)
            pair = (client, upstream)
            with self._lock:
                self._pairs.add(pair)
                self.connections += 1
            for a, b in ((client, upstream), (upstream, client)):
                threading.Thread(target=self._pump, args=(a, b, pair), daemon=True).start()

    def _pump(self, src: socket.socket, dst: socket.socket, pair) -> None:
        try:
            while data := src.recv(65536):
                dst.sendall(data)
        except OSError:
            pass
        finally:
            self._close(pair)

    def _close(self, pair) -> None:
        with self._lock:
            self._pairs.discard(pair)
        for s in pair:
            with contextlib.suppress(OSError):
                s.shutdown(socket.SHUT_RDWR)
            s.close()

    def drop(self) -> int:
        """Close every connection the proxy carries now; returns how many."""
        with self._lock:
            pairs = list(self._pairs)
        for pair in pairs:
            self._close(pair)
        return len(pairs)

    def cut(self) -> None:
        self._up.clear()
        self.drop()

    def restore(self) -> None:
        self._up.set()

    def close(self) -> None:
        self._closed = True
        self.cut()
        self._listener.close()


class WorkerSlot:
    """A worker that is started again after it was killed, as a process supervisor would."""

    def __init__(self, make):
        self._make = make
        self.worker: Worker = make().start()
        self.restarts = 0

    @property
    def main_pid(self) -> int:
        assert self.worker.proc is not None
        return self.worker.proc.pid

    def pids(self) -> set[int]:
        return {self.main_pid, *children_of(self.main_pid)}

    def kill_main(self) -> list[int]:
        """SIGKILL the main process and its pool processes; returns the pids killed."""
        pids = [self.main_pid, *children_of(self.main_pid)]
        for pid in pids:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        assert self.worker.proc is not None
        self.worker.proc.wait()
        return pids

    def restart(self) -> None:
        self.worker.stop()
        self.worker = self._make().start()
        self.restarts += 1

    def stop(self) -> None:
        self.worker.stop()


class WebServer:
    """gunicorn serving the project with the given environment."""

    def __init__(self, env: dict[str, str], log: Path):
        self.port = free_port()
        self.env = env
        self.log_path = log
        self.proc: subprocess.Popen | None = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self) -> WebServer:
        cmd = [sys.executable, "-m", "gunicorn", "ujiweb.wsgi", "--bind",
               f"127.0.0.1:{self.port}", "--workers", "2", "--timeout", "120",
               "--no-control-socket"]  # fmt: skip
        self._log = self.log_path.open("ab")
        self.proc = subprocess.Popen(
            cmd, cwd=ROOT, env=self.env, stdout=self._log, stderr=subprocess.STDOUT
        )
        wait_until_listening(self.port, timeout=60, what="gunicorn", proc=self.proc)
        return self

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.proc is not None:
            self._log.close()
