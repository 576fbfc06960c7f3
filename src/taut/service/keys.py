"""CURVE key files for ``taut serve``: generate them, load them, admit only known clients.

ZeroMQ's CURVE (CurveZMQ, elliptic-curve authentication and encryption) with
pyzmq's :mod:`zmq.auth`: certificate files in ZeroMQ's own text format,
``NAME.key`` (public) and ``NAME.key_secret`` (public and secret).  A server
admits only the clients whose public certificate lies in its
``authorized_clients`` folder; a client must know the server's public key to
complete the handshake at all.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import zmq
import zmq.auth
from zmq.auth.thread import ThreadAuthenticator

from taut.errors import ConfigError


def generate_keys(folder: str | Path) -> dict[str, Path]:
    """Write a server and a client key pair into ``folder`` (created), and admit the client.

    Writes ``server.key``, ``server.key_secret``, ``client.key``,
    ``client.key_secret`` and ``authorized_clients/client.key``; the secret
    files are created readable by their owner only (mode 0600 from the
    start), the public ones 0644.

    Parameters
    ----------
    folder : str or Path
        Where to write them.

    Returns
    -------
    dict
        The paths by role: ``server_public``, ``server_secret``,
        ``client_public``, ``client_secret``, ``authorized_clients``.

    Raises
    ------
    ConfigError
        If the folder already holds keys (they are never overwritten) or cannot be written.
    """
    folder = Path(folder)
    existing = [name for name in ("server.key", "server.key_secret", "client.key", "client.key_secret")
                if (folder / name).exists()]
    if existing:
        raise ConfigError(f"--keygen {folder}: already holds {', '.join(existing)}; keys are never overwritten, "
                          "choose an empty folder")
    # Every file is created readable by its owner only (no moment at which a secret key is readable by
    # others); the public ones are opened up afterwards.
    previous_umask = os.umask(0o077)
    try:
        authorized = folder / "authorized_clients"
        authorized.mkdir(parents=True, exist_ok=True)
        paths: dict[str, Path] = {}
        for role in ("server", "client"):
            public, secret = zmq.auth.create_certificates(folder, role)
            paths[f"{role}_public"], paths[f"{role}_secret"] = Path(public), Path(secret)
        shutil.copy(paths["client_public"], authorized / "client.key")
        for public_file in (paths["server_public"], paths["client_public"], authorized / "client.key"):
            os.chmod(public_file, 0o644)
    except OSError as error:
        raise ConfigError(f"--keygen {folder}: cannot write the keys: {error.strerror}") from None
    finally:
        os.umask(previous_umask)
    paths["authorized_clients"] = authorized
    return paths


def load_key_pair(path: str | Path, field: str, secret: bool) -> tuple[bytes, bytes | None]:
    """(public, secret) keys of a certificate file; ``secret`` demands the secret half.

    Parameters
    ----------
    path : str or Path
        The certificate file.
    field : str
        The config key that named it, for messages.
    secret : bool
        Whether the secret key is required.

    Returns
    -------
    public, secret : bytes
        ``secret`` is None when the file has none and none is required.

    Raises
    ------
    ConfigError
        Missing or unreadable file, or no secret key where one is needed; names ``field``.
    """
    try:
        public, secret_key = zmq.auth.load_certificate(path)
    except (OSError, ValueError) as error:
        raise ConfigError(f"{field}: cannot read a CURVE certificate from {path}: {error}") from None
    if secret and secret_key is None:
        raise ConfigError(f"{field}: {path} holds no secret key (use the .key_secret file written by "
                          "taut serve --keygen)")
    return public, secret_key


def secure_server_socket(context: zmq.Context, socket: zmq.Socket, server_secret_key: Path,
                         authorized_clients: Path) -> ThreadAuthenticator:
    """Make ``socket`` a CURVE server that admits only the clients in ``authorized_clients``.

    Returns the running authenticator (stop it when the socket closes).

    Parameters
    ----------
    context : zmq.Context
        The socket's context (the authenticator runs in it).
    socket : zmq.Socket
        The server socket, not yet bound.
    server_secret_key : Path
        The server's secret certificate file.
    authorized_clients : Path
        The folder of the admitted clients' public ``*.key`` files.

    Returns
    -------
    zmq.auth.thread.ThreadAuthenticator

    Raises
    ------
    ConfigError
        Unreadable key file, or a client folder without any ``*.key`` file.
    """
    public, secret = load_key_pair(server_secret_key, "curve.server_secret_key", secret=True)
    if not authorized_clients.is_dir() or not any(authorized_clients.glob("*.key")):
        raise ConfigError(f"curve.authorized_clients: {authorized_clients} is no folder of client public keys "
                          "(*.key); no client could connect")
    authenticator = ThreadAuthenticator(context)
    authenticator.start()
    authenticator.configure_curve(domain="*", location=str(authorized_clients))
    socket.curve_secretkey = secret
    socket.curve_publickey = public
    socket.curve_server = True
    return authenticator


def secure_client_socket(socket: zmq.Socket, server_key: str | Path, client_key: str | Path) -> None:
    """Make ``socket`` a CURVE client of the server whose public certificate is ``server_key``.

    Parameters
    ----------
    socket : zmq.Socket
        Not yet connected.
    server_key : path
        The server's public certificate (``server.key``).
    client_key : path
        This client's secret certificate (``client.key_secret``), whose public
        half the server lists in its ``authorized_clients``.
    """
    server_public, _ = load_key_pair(server_key, "server_key", secret=False)
    public, secret = load_key_pair(client_key, "client_key", secret=True)
    socket.curve_serverkey = server_public
    socket.curve_publickey = public
    socket.curve_secretkey = secret
