"""The decision log file: append-only JSON lines, rotated by size.

At 5 Hz a record is ~2.5 kB with 4 targets (more with more targets), i.e. ~1 GB per day, so the
log rotates like ``logging.handlers.RotatingFileHandler``: when a line would take the current file
past ``max_bytes``, ``decisions.jsonl`` becomes ``decisions.1.jsonl``, ``decisions.1.jsonl``
becomes ``decisions.2.jsonl`` and so on; the file beyond ``backups`` is deleted.  The numbered
suffix goes before the extension so every part is still a ``*.jsonl`` file.  ``parts(path)``
lists the parts oldest first (``service.report`` reads a run from them).

A rotation that fails (e.g. a file system that refuses the rename) is logged and counted
(``rotate_errors``); the current file is reopened and the line written there, and the next attempt
waits until the file has grown by another ``max_bytes``, so a broken rotation does not stop the log.
Parts numbered above ``backups`` (left by a larger setting) are deleted at the next rotation.
"""

from __future__ import annotations

import logging
import os
import re
from pathlib import Path
from typing import IO

__all__ = ["RotatingJsonl", "part_path", "parts"]

log = logging.getLogger("usv_colav.records")


def part_path(path: Path, k: int) -> Path:
    """Part ``k`` of ``path`` (0 = the current file): ``decisions.jsonl`` -> ``decisions.<k>.jsonl``."""
    path = Path(path)
    return path if k == 0 else path.with_name(f"{path.stem}.{k}{path.suffix}")


def _part_number(path: Path, p: Path) -> int | None:
    """k if ``p`` is part k >= 1 of the log ``path`` (``<stem>.<k>.jsonl``, no leading zeros)."""
    m = re.fullmatch(re.escape(path.stem) + r"\.([1-9]\d*)" + re.escape(path.suffix), p.name)
    return int(m.group(1)) if m else None


def parts(path: Path) -> list[Path]:
    """The existing parts of the log ``path``, oldest first (``decisions.<N>.jsonl`` ...
    ``decisions.1.jsonl``, ``decisions.jsonl``)."""
    path = Path(path)
    numbered = []
    if path.parent.is_dir():
        for p in path.parent.iterdir():
            k = _part_number(path, p)
            if k is not None and p.is_file():
                numbered.append((k, p))
    out = [p for _, p in sorted(numbered, reverse=True)]
    if path.is_file():
        out.append(path)
    return out


class RotatingJsonl:
    """Append text lines to ``path``; rotate when a line would make it exceed ``max_bytes``
    (0 = never), keeping ``backups`` older parts.  Lines are written through a line-buffered text
    file (each ``write`` reaches the OS at once, so a crash loses at most the current line).  A line
    longer than ``max_bytes`` gets a part of its own.  If the file cannot be reopened (after a
    rotation, e.g. a full or read-only disk), ``write`` raises ``OSError`` and tries again on the
    next line, so the log resumes when the disk does."""

    def __init__(self, path: Path, max_bytes: int = 0, backups: int = 0):
        if max_bytes < 0 or backups < 0:
            raise ValueError(f"max_bytes and backups must be >= 0, got {max_bytes}, {backups}")
        self.path = Path(path)
        self.max_bytes = int(max_bytes)
        self.backups = int(backups)
        self.rotations = 0
        self.rotate_errors = 0
        self._f: IO[str] | None = None
        self._opened = False
        self._size = 0
        self._limit = self.max_bytes   # rotate when a line would take the file past this size

    def open(self) -> "RotatingJsonl":
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = self.path.open("a", encoding="utf-8", buffering=1)
        self._size = self._f.tell()
        self._opened = True
        return self

    @property
    def size_bytes(self) -> int:
        return self._size

    def write(self, line: str) -> None:
        """Append ``line`` (including its newline).  Sizes are counted in UTF-8 bytes."""
        if not self._opened:
            raise ValueError("RotatingJsonl is not open")
        n = len(line) if line.isascii() else len(line.encode("utf-8"))
        if self._f is None:     # the last reopen failed: try again (raises OSError if it still fails)
            self.open()
        if self.max_bytes and self._size > 0 and self._size + n > self._limit:
            try:
                self._rotate()
            except OSError as exc:
                self.rotate_errors += 1
                self._limit = self._size + self.max_bytes
                log.warning("event=records_rotate_failed path=%s error=%r (next try after %d bytes)",
                            self.path, exc, self.max_bytes)
            if self._f is None:
                self.open()
        self._f.write(line)
        self._size += n

    def _rotate(self) -> None:
        self._f.close()
        self._f = None
        try:
            if self.backups == 0:
                self.path.unlink(missing_ok=True)
            else:
                for k in range(self.backups - 1, -1, -1):
                    src = part_path(self.path, k)
                    if src.exists():
                        os.replace(src, part_path(self.path, k + 1))
            for p in parts(self.path):   # parts beyond ``backups`` (e.g. left by a larger setting)
                m = _part_number(self.path, p)
                if m is not None and m > self.backups:
                    p.unlink(missing_ok=True)
            self.rotations += 1
            self._limit = self.max_bytes
        finally:
            try:
                self.open()
            except OSError:
                self._f = None
                raise

    def close(self) -> None:
        if self._f is not None:
            self._f.close()
            self._f = None
        self._opened = False
