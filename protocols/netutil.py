"""Small socket and asyncio helpers shared by the service, the plant, the tools, tests and benches."""

from __future__ import annotations

import asyncio
import socket
from typing import Iterable

__all__ = ["free_port", "cancel_and_wait"]


def free_port(kind: int = socket.SOCK_STREAM, host: str = "127.0.0.1") -> int:
    """A port free on ``host`` right now for ``kind`` (``socket.SOCK_STREAM`` or ``SOCK_DGRAM``):
    bind to 0, read, close.  For tests, benches and the demo (loopback only)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


async def cancel_and_wait(tasks: Iterable[asyncio.Future | None]) -> None:
    """Cancel every task (None entries are skipped), then wait for each to finish; their
    cancellation and any exception they end with are swallowed (shutdown paths)."""
    tasks = [t for t in tasks if t is not None]
    for t in tasks:
        t.cancel()
    for t in tasks:
        try:
            await t
        except (asyncio.CancelledError, Exception):
            pass
