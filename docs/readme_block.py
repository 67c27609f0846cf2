"""Keep a generated block of README.md between two marker comments up to date.

Shared by ``docs/make_key_tables.py`` and ``docs/make_bench_table.py``:

* no option: print the block;
* ``--write``: replace the block in README.md;
* ``--check``: exit 1 (and say so) when README.md's block differs from the generated one.
"""
from __future__ import annotations

import sys
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def replace_block(text: str, block: str, start: str, end: str) -> str:
    """``text`` with the part between the markers replaced by ``block``."""
    i, j = text.index(start), text.index(end)
    return text[: i + len(start)] + "\n" + block + text[j:]


def publish(block: str, start: str, end: str, argv: list[str], script: str) -> int:
    """Print, write (``--write``) or check (``--check``) the block; returns the exit code."""
    if "--write" in argv:
        text = README.read_text(encoding="utf-8")
        README.write_text(replace_block(text, block, start, end), encoding="utf-8")
        print(f"updated {README}")
    elif "--check" in argv:
        text = README.read_text(encoding="utf-8")
        if replace_block(text, block, start, end) != text:
            print(f"{README}: the block between {start} and {end} is stale; "
                  f"run python docs/{script} --write", file=sys.stderr)
            return 1
        print(f"{README}: the block between {start} and {end} is up to date")
    else:
        sys.stdout.write(block)
    return 0
