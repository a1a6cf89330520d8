"""Command-line parsing whose usage errors are one line, like every other error of the tools."""
from __future__ import annotations

import argparse
import sys
from typing import NoReturn

EXIT_USAGE = 2


def one_line(text: object) -> str:
    """``text`` with its unprintable characters escaped (a newline in a file name, say): one line, always."""
    return "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in str(text))


def say_error(program: str, error: object) -> None:
    """The one line an executable ends with for a bad input: ``program: what was wrong``."""
    print(f"{program}: {one_line(error)}", file=sys.stderr)


class OneLineParser(argparse.ArgumentParser):
    """argparse with the usage error on one line (``prog: reason (see prog --help)``) and exit status 2."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{self.prog}: {one_line(message)} (see {self.prog} --help)\n")
        sys.exit(EXIT_USAGE)
