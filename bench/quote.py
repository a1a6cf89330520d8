"""Copy the latest benchmark outputs (bench/results/NAME.txt) into the quoted blocks of the docs.

    .venv/bin/python bench/quote.py

A block in README.md or docs/*.md is a ```text fence whose first line is `$ .venv/bin/python bench/NAME.py`;
everything up to the closing fence is replaced by bench/results/NAME.txt. `make bench` writes the
results and runs this; test/test_package.py checks that the docs and the results agree.
"""
from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BLOCK = re.compile(r"(```text\n\$ \.venv/bin/python bench/(\w+)\.py\n)(.*?)(```)", re.S)


def documents() -> list[Path]:
    """Where benchmark outputs are quoted."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def main() -> None:
    def fill(match: re.Match) -> str:
        results = ROOT / "bench" / "results" / f"{match.group(2)}.txt"
        return match.group(1) + results.read_text().rstrip("\n") + "\n" + match.group(4)

    for document in documents():
        document.write_text(BLOCK.sub(fill, document.read_text()))


if __name__ == "__main__":
    main()
