"""The one error type of the bag tools: its message names the file."""
from __future__ import annotations

from pathlib import Path


class BagError(Exception):
    """A bag that cannot be written or read as asked."""

    def __init__(self, path: str | Path, reason: str) -> None:
        super().__init__(f"{path}: {reason}")
        self.path = Path(path)
        self.reason = reason
