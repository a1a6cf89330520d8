"""Command-line parsing whose usage errors are one line, like every other error of the tools."""
from __future__ import annotations

import argparse
import sys
from typing import NoReturn

EXIT_USAGE = 2


class OneLineParser(argparse.ArgumentParser):
    """argparse with the usage error on one line (``prog: reason (see prog --help)``) and exit status 2."""

    def error(self, message: str) -> NoReturn:
        shown = "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in message)
        sys.stderr.write(f"{self.prog}: {shown} (see {self.prog} --help)\n")
        sys.exit(EXIT_USAGE)
