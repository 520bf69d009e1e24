"""Reader wire protocols; each family is one module implementing ``base.ReaderProtocol``."""

from __future__ import annotations

from rfid_reader_driver.protocols.base import ProtocolError, ReaderProtocol
from rfid_reader_driver.protocols.m100 import M100Protocol

PROTOCOLS: dict[str, type] = {M100Protocol.name: M100Protocol}


def get_protocol(name: str) -> ReaderProtocol:
    """A protocol by name ('m100'); ProtocolError for an unknown name."""
    cls = PROTOCOLS.get(name) if isinstance(name, str) else None
    if cls is None:
        raise ProtocolError(f'unknown reader protocol {name!r}; known: {sorted(PROTOCOLS)}')
    return cls()


__all__ = ['PROTOCOLS', 'ProtocolError', 'ReaderProtocol', 'get_protocol']
