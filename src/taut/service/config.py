"""Settings of ``taut serve`` (a ``server.toml``): endpoint, limits, policy, CURVE keys.

```toml
bind = "tcp://127.0.0.1:5757"      # or "ipc:///run/taut/taut.ipc"; port "*" picks a free one

[limits]
sessions = 64                      # open sessions at once, all clients
client_sessions = 16               # open sessions of one client
workers = 16                       # sessions in worker processes at once (one process each)
message_bytes = 65536              # largest request
client_bytes = 1048576             # requests of one client waiting for its worker sessions
total_bytes = 16777216             # the same for all clients together
n = 64                             # largest number of cables
m = 12                             # largest number of wrench rows
idle_expiry = 600.0                # s without a request before a session is closed
deadline = 0.05                    # s: hard limit of one solve or reset
open_deadline = 1.0                # s: hard limit of one open (it builds the solver: probe solves, compiles)
time_limit = 0.025                 # s: largest (and default) time_limit of a session
rtol = 1e-5                        # largest verification tolerance a client may set (default 1e-6)
compiled_problems = 16             # cvxpy's compiled problems kept per session (least recently used go)

[policy]                           # what clients may open and set (default: taut's, serve_policy.toml)

[curve]                            # authentication and encryption (ZeroMQ CURVE)
server_secret_key = "keys/server.key_secret"
authorized_clients = "keys/authorized_clients"
```

Relative key paths are relative to the file.  The tables are taut's strict
settings tables (:class:`taut.settings.SettingsTable`): unknown keys and wrong
types are errors that name the key path.
"""

from __future__ import annotations

import ipaddress
from pathlib import Path
from typing import Any

from pydantic import Field, field_validator

from taut.errors import ConfigError
from taut.io import read_toml
from taut.service.policy import PolicyConfig, check_against, taut_policy
from taut.settings import SettingsTable, validate_table

#: Where ``taut serve`` listens without ``--bind``: loopback only.
DEFAULT_BIND = "tcp://127.0.0.1:5757"


class LimitsConfig(SettingsTable):
    """What one server accepts and spends; beyond these a request is refused (``session-limit``,
    ``too-large``, ``queue-full``) or its session closed (``deadline``)."""

    sessions: int = Field(64, ge=1, le=100_000, description="open sessions at once, all clients")
    client_sessions: int = Field(16, ge=1, le=100_000, description="open sessions of one client identity")
    workers: int = Field(16, ge=0, le=1024,
                         description="sessions in worker processes at once, one process each")
    spare_workers: int = Field(2, ge=0, le=64, description="worker processes kept started and idle")
    message_bytes: int = Field(65_536, ge=1024, le=64 * 2**20, description="largest request, bytes")
    client_bytes: int = Field(2**20, ge=1024, le=2**34,
                              description="bytes of one client's requests waiting for its worker sessions")
    total_bytes: int = Field(16 * 2**20, ge=1024, le=2**36,
                             description="bytes of all clients' requests waiting for worker sessions")
    n: int = Field(64, ge=1, le=4096, description="largest number of cables (columns of W)")
    m: int = Field(12, ge=1, le=4096, description="largest number of wrench rows (rows of W)")
    idle_expiry: float = Field(600.0, gt=0.0, description="s without a request before a session is closed")
    deadline: float = Field(0.05, ge=0.001, le=60.0,
                            description="s: hard limit of one solve or reset (policy may set per back-end)")
    open_deadline: float = Field(1.0, ge=0.001, le=60.0,
                                 description="s: hard limit of one open (a back-end's own deadline if longer)")
    time_limit: float = Field(0.025, gt=0.0, le=60.0,
                              description="s: largest and default time_limit of a session (at most its deadline)")
    rtol: float = Field(1e-5, gt=0.0, le=0.1,
                        description="largest rtol_residual, rtol_bound, rtol_gap a client may set")
    compiled_problems: int = Field(16, ge=1, le=4096,
                                   description="compiled problems a session's cvxpy back-end keeps (LRU)")


class CurveConfig(SettingsTable):
    """ZeroMQ CURVE: the server's secret key and the public keys of the clients it admits."""

    server_secret_key: str = Field(description="secret certificate file written by taut serve --keygen")
    authorized_clients: str = Field(description="folder of client public certificates (*.key)")


class ServerConfig(SettingsTable):
    """The whole ``server.toml``."""

    bind: str = Field(DEFAULT_BIND, description="ZeroMQ endpoint: ipc://PATH or tcp://HOST:PORT")
    limits: LimitsConfig = Field(default_factory=LimitsConfig, description="what one server accepts")
    policy: PolicyConfig = Field(default_factory=taut_policy,
                                 description="what clients may open and set (default: taut's policy)")
    curve: CurveConfig | None = Field(None, description="CURVE keys (required off loopback unless --insecure)")

    @field_validator("bind")
    @classmethod
    def _endpoint(cls, value: str) -> str:
        endpoint_host(value)
        return value


def endpoint_host(endpoint: str) -> str | None:
    """The host of a ``tcp://HOST:PORT`` endpoint, None for ``ipc://``.

    Parameters
    ----------
    endpoint : str
        A ZeroMQ endpoint.

    Returns
    -------
    str or None

    Raises
    ------
    ConfigError
        Any other transport, or a tcp endpoint without ``:PORT``.
    """
    if endpoint.startswith("ipc://") and len(endpoint) > len("ipc://"):
        return None
    if not endpoint.startswith("tcp://"):
        raise ConfigError(f"endpoint must be ipc://PATH or tcp://HOST:PORT, got {endpoint!r}")
    host, sep, port = endpoint[len("tcp://"):].rpartition(":")
    if not sep or not host or not (port == "*" or (port.isdigit() and 0 < int(port) < 65536)):
        raise ConfigError(f"endpoint must be tcp://HOST:PORT with a port 1-65535 or *, got {endpoint!r}")
    return host


def is_loopback(endpoint: str) -> bool:
    """True for ``ipc://PATH`` and for tcp on 127.0.0.0/8, ::1 or ``localhost``; False for anything else.

    An abstract socket (``ipc://@NAME``) is not loopback: it has no file, so no
    file permission keeps any local user from connecting to it.

    Parameters
    ----------
    endpoint : str
        A ZeroMQ endpoint.

    Returns
    -------
    bool
    """
    host = endpoint_host(endpoint)
    if host is None:
        return not endpoint.startswith("ipc://@")
    host = host.strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:  # '*', an interface name or a host name: not provably loopback
        return False


def parse_server_config(data: dict[str, Any], source: str = "<server config>",
                        folder: Path | None = None) -> ServerConfig:
    """Validate a parsed ``server.toml``; relative key paths are taken from ``folder``.

    Parameters
    ----------
    data : dict
        The parsed document.
    source : str
        Where it came from, for messages.
    folder : Path, optional
        The folder relative key paths are taken from (None: as given).

    Returns
    -------
    ServerConfig

    Raises
    ------
    ConfigError
        Naming the key path of every problem, or a ``[policy]`` that allows
        more than taut's own (:func:`taut.service.policy.check_against`).
    """
    config = validate_table(ServerConfig, data, source)
    if "policy" in data:
        try:
            check_against(config.policy, taut_policy())
        except ConfigError as error:
            raise ConfigError(f"{source}: {error}") from None
    if config.curve is not None and folder is not None:
        curve = CurveConfig(server_secret_key=str(folder / config.curve.server_secret_key),
                            authorized_clients=str(folder / config.curve.authorized_clients))
        config = config.model_copy(update={"curve": curve})
    return config


def load_server_config(path: str | Path | None) -> ServerConfig:
    """Read ``server.toml`` (the defaults without a path).

    Parameters
    ----------
    path : str or Path or None
        The file; relative key paths in it are taken from its folder.

    Returns
    -------
    ServerConfig

    Raises
    ------
    ConfigError
        Unreadable file, TOML syntax error, or an invalid key (its path named).
    """
    if path is None:
        return ServerConfig()
    path = Path(path)
    return parse_server_config(read_toml(path), str(path), path.parent)
