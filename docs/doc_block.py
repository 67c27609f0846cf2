"""Write or check a generated page of ``docs/``, or a generated block inside one.

Shared by the ``docs/make_*.py`` scripts:

* no option: print the text;
* ``--write``: write it (a whole page, or the part between two marker comments);
* ``--check``: exit 1, saying so, when the committed text differs from the generated one.
"""
from __future__ import annotations

import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent


def replace_block(text: str, block: str, start: str, end: str) -> str:
    """``text`` with the part between the markers replaced by ``block``."""
    i, j = text.index(start), text.index(end)
    return text[: i + len(start)] + "\n" + block + text[j:]


def publish_page(text: str, path: Path, argv: list[str], script: str) -> int:
    """Print, write (``--write``) or check (``--check``) a whole generated page."""
    if "--write" in argv:
        path.write_text(text, encoding="utf-8")
        print(f"updated {path}")
    elif "--check" in argv:
        if not path.is_file() or path.read_text(encoding="utf-8") != text:
            print(f"{path} is stale; run python docs/{script} --write", file=sys.stderr)
            return 1
        print(f"{path} is up to date")
    else:
        sys.stdout.write(text)
    return 0


def publish_block(block: str, path: Path, start: str, end: str, argv: list[str],
                  script: str) -> int:
    """Print, write (``--write``) or check (``--check``) the block between the markers."""
    if "--write" in argv:
        text = path.read_text(encoding="utf-8")
        path.write_text(replace_block(text, block, start, end), encoding="utf-8")
        print(f"updated {path}")
    elif "--check" in argv:
        text = path.read_text(encoding="utf-8")
        if replace_block(text, block, start, end) != text:
            print(f"{path}: the block between {start} and {end} is stale; "
                  f"run python docs/{script} --write", file=sys.stderr)
            return 1
        print(f"{path}: the block between {start} and {end} is up to date")
    else:
        sys.stdout.write(block)
    return 0
