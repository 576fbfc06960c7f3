"""``taut serve``: the allocator as a service for controllers outside Python (ZeroMQ, MessagePack).

Modules: :mod:`~taut.service.protocol` (the wire format),
:mod:`~taut.service.sessions` (each session an ``Allocator``),
:mod:`~taut.service.dispatch` (requests to sessions), :mod:`~taut.service.transport`
(the ROUTER socket, signals), :mod:`~taut.service.config` (``server.toml``),
:mod:`~taut.service.keys` (CURVE), :mod:`~taut.service.client` (the Python client).
The protocol is specified in docs/service.md.

Needs the ``service`` extra: ``pip install "taut[service]"`` (pyzmq, msgpack).
"""

import lazy_loader

from taut.optional import require_installed

for _module in ("zmq", "msgpack"):
    require_installed(_module, "service", "taut serve and its client (taut.service)")

__getattr__, __dir__, __all__ = lazy_loader.attach_stub(__name__, __file__)
