"""Start ``taut serve`` in a subprocess and wait until it listens (tests, benchmarks, your own scripts).

The server's log goes to a file; its endpoint is read back from the
``listening on`` line, so ``tcp://127.0.0.1:*`` (a free port) works.  Every
server started here also gets ``--stop-after``: it stops by itself even if
the process that started it dies.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Mapping
from pathlib import Path

from taut.errors import ServiceError, ServiceUnavailable


class ServerProcess:
    """``python -m taut.cli serve --config FILE --bind ENDPOINT --stop-after S``.

    Parameters
    ----------
    folder : Path
        Where the config file and the log go (the server's working folder).
    bind : str
        Endpoint to bind; ``tcp://127.0.0.1:*`` picks a free port.
    config : str
        ``server.toml`` text (``bind`` is given by ``bind``).
    lifetime : float
        Seconds after which the server stops by itself.
    environment : Mapping, optional
        Variables added to this process's environment for the server's (e.g. ``PYTHONPATH`` to serve another
        tree's taut).
    """

    def __init__(self, folder: Path, bind: str, config: str = "", lifetime: float = 300.0,
                 environment: Mapping[str, str] | None = None) -> None:
        self.folder = Path(folder)
        self.environment = {**os.environ, **environment} if environment else None
        self.bind = bind
        self.lifetime = lifetime
        self.config_path = self.folder / "server.toml"
        self.config_path.write_text(config)
        self.log_path = self.folder / f"server-{time.monotonic_ns()}.log"
        self.process: subprocess.Popen[bytes] | None = None
        self.endpoint = ""

    def start(self, timeout: float = 30.0) -> ServerProcess:
        """Start the server and wait until it listens; sets :attr:`endpoint`.

        Parameters
        ----------
        timeout : float
            How long to wait for it to listen, s.

        Returns
        -------
        ServerProcess
            Itself.

        Raises
        ------
        ServiceUnavailable
            The server exited, or did not listen within ``timeout`` s (its log is in the message).
        """
        with self.log_path.open("wb") as log:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "taut.cli", "serve", "--config", str(self.config_path), "--bind", self.bind,
                 "--stop-after", str(self.lifetime)],
                stdout=subprocess.DEVNULL, stderr=log, cwd=self.folder, env=self.environment)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            match = re.search(r"listening on (\S+)", self.log())
            if match:
                self.endpoint = match.group(1)
                return self
            if self.process.poll() is not None:
                raise ServiceUnavailable(f"taut serve exited with {self.process.returncode}: {self.log()}")
            time.sleep(0.02)
        self.kill()
        raise ServiceUnavailable(f"taut serve did not listen within {timeout} s: {self.log()}")

    def log(self) -> str:
        """What the server has logged so far."""
        return self.log_path.read_text(errors="replace")

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 20.0) -> int:
        """Send ``sig`` and return the exit code (killed if it does not exit within ``timeout`` s).

        Parameters
        ----------
        sig : int
            The signal to send (SIGTERM: a clean stop).
        timeout : float
            How long to wait before killing it, s.

        Returns
        -------
        int
            The server's exit code.
        """
        if self.process is None:
            raise ServiceError("the server was never started")
        if self.process.poll() is None:
            self.process.send_signal(sig)
        try:
            return self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            raise

    def kill(self) -> None:
        """SIGKILL (no goodbye: a crash as far as the clients can tell)."""
        if self.process is not None and self.process.poll() is None:
            self.process.kill()
            self.process.wait(10)
