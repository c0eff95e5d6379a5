"""A Rerun web viewer bound to 127.0.0.1 only, as a child process of the review.

The SDK's own servers (`rr.serve_grpc`, `rr.serve_web_viewer`) bind all interfaces; the `rerun`
binary takes `--bind`. The child serves gRPC (the review streams to it) and the web viewer, and
is stopped when the review ends (on Linux also when the review dies).
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from urllib.parse import quote

HOST = "127.0.0.1"
STOP_TIMEOUT_S = 5.0


def rerun_binary() -> Path:
    """The `rerun` executable bundled with the SDK (or RERUN_CLI_PATH), not its Python wrapper,
    whose child would outlive a stopped wrapper."""
    if os.environ.get("RERUN_CLI_PATH"):
        return Path(os.environ["RERUN_CLI_PATH"])
    import rerun_cli
    return Path(rerun_cli.__file__).with_name("rerun.exe" if sys.platform == "win32" else "rerun")


def _death_signal_setter():
    """For the child, before exec: SIGTERM when the parent dies (Linux prctl PR_SET_PDEATHSIG).

    Resolved in the parent, so that the child runs no import between fork and exec.
    """
    if sys.platform != "linux":
        return None
    import ctypes
    prctl = ctypes.CDLL(None, use_errno=True).prctl
    return lambda: prctl(1, int(signal.SIGTERM))


def _listening(port: int) -> bool:
    with socket.socket() as probe:
        probe.settimeout(0.2)
        return probe.connect_ex((HOST, port)) == 0


class LoopbackViewer:
    """`with LoopbackViewer(grpc_port, web_port) as viewer:` stream to `viewer.grpc_url`."""

    def __init__(self, grpc_port: int = 9876, web_port: int = 9090, startup_timeout_s: float = 30.0):
        self.grpc_port, self.web_port = grpc_port, web_port
        self.startup_timeout_s = startup_timeout_s
        self.process: subprocess.Popen | None = None
        self._log = None

    @property
    def grpc_url(self) -> str:
        return f"rerun+http://{HOST}:{self.grpc_port}/proxy"

    @property
    def web_url(self) -> str:
        return f"http://{HOST}:{self.web_port}/?url={quote(self.grpc_url, safe='')}"

    def __enter__(self) -> "LoopbackViewer":
        for port in (self.grpc_port, self.web_port):
            if _listening(port):
                raise RuntimeError(f"port {port} on {HOST} is already in use")
        self._log = tempfile.TemporaryFile()
        command = [str(rerun_binary()), "--serve-web", "--bind", HOST, "--port", str(self.grpc_port),
                   "--web-viewer-port", str(self.web_port)]
        self.process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=self._log,
                                        stderr=subprocess.STDOUT,
                                        preexec_fn=_death_signal_setter())
        try:
            self._wait_until_listening()
        except BaseException:
            self.stop()
            raise
        return self

    def _wait_until_listening(self) -> None:
        deadline = time.monotonic() + self.startup_timeout_s
        while not (_listening(self.grpc_port) and _listening(self.web_port)):
            if self.process.poll() is not None:
                raise RuntimeError(f"the rerun viewer exited ({self.process.returncode}): "
                                   f"{self._log_tail()}")
            if time.monotonic() > deadline:
                raise RuntimeError(f"the rerun viewer did not start in {self.startup_timeout_s:g} s: "
                                   f"{self._log_tail()}")
            time.sleep(0.1)

    def _log_tail(self) -> str:
        self._log.seek(0)
        return self._log.read().decode(errors="replace")[-2000:]

    def stop(self) -> None:
        """Terminate the child (kill it if it does not stop) and wait for it."""
        if self.process is not None and self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        if self._log is not None:
            self._log.close()
            self._log = None

    def __exit__(self, *exc_info) -> None:
        self.stop()


def _raise_interrupt(signum, frame) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


class stop_on_terminate:
    """While active, SIGINT, SIGTERM and SIGHUP raise KeyboardInterrupt, so `with` blocks (the
    viewer's) unwind and stop their children. SIGINT too, because a process started with SIGINT
    ignored (inherited from its parent, as under some launchers) would not stop on Ctrl-C."""

    SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP")
                    if hasattr(signal, name))

    def __enter__(self):
        self._previous = {sig: signal.signal(sig, _raise_interrupt) for sig in self.SIGNALS}
        return self

    def __exit__(self, *exc_info) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def serve_until_interrupted(viewer: LoopbackViewer) -> None:
    """Print the viewer's address, then wait for Ctrl-C (or SIGTERM, SIGHUP) or the viewer's exit."""
    try:
        print(f"viewer (pid {viewer.process.pid}): {viewer.web_url} ; Ctrl-C to stop", flush=True)
        while viewer.process.poll() is None:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
