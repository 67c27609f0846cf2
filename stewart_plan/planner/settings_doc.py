"""docs/sqp_settings.md from the settings' docstrings: ``python -m
stewart_plan.planner.settings_doc [PATH]`` writes it (:func:`settings_markdown`)."""
from __future__ import annotations

import inspect
import re

from .settings import KnownFutureSettings, SQPSettings

__all__ = ["settings_markdown", "documented"]


def documented(cls) -> list[tuple[str, list[str], str]]:
    """(group, field names, text) of each field paragraph of ``cls``'s docstring: a
    paragraph opens with its fields' names in double backquotes, then a colon."""
    out, group = [], ""
    for block in inspect.cleandoc(cls.__doc__).split("\n\n")[1:]:
        lines = block.splitlines()
        if lines and not lines[0].startswith((" ", "``")):
            group, lines = lines[0].strip(), lines[1:]
        text = " ".join(line.strip() for line in lines)
        head, sep, rest = text.partition(": ")
        names = re.findall(r"``(\w+)``", head)
        if sep and names and head.startswith("``"):
            out.append((group, names, rest))
    return out


def _markdown(text: str) -> str:
    """reST to Markdown for one table cell: roles and literals to code, one line."""
    text = re.sub(r":\w+:`~?\.?([\w.]+)`", r"`\1`", text).replace("``", "`")
    return " ".join(text.split()).replace("|", "/")


def settings_markdown() -> str:
    """docs/sqp_settings.md: a table of every setting of :class:`SQPSettings` and
    :class:`KnownFutureSettings` with its default and meaning, from their docstrings."""
    parts = ["# Solver settings\n",
             "Generated from the docstrings of `stewart_plan/planner/settings.py` "
             "(`python -m stewart_plan.planner.settings_doc`); Python only, through "
             "`PlannerOptions(sqp=SQPSettings(...), known_future=KnownFutureSettings(...))`."
             "\n"]
    for cls, attr in ((SQPSettings, "sqp"), (KnownFutureSettings, "known_future")):
        default = cls()
        parts += [f"\n## `PlannerOptions.{attr}`: `{cls.__name__}`\n",
                  _markdown(inspect.cleandoc(cls.__doc__).split("\n\n")[0]) + "\n",
                  "\n| group | setting = default | meaning, unit, why the default |",
                  "|---|---|---|"]
        for group, names, text in documented(cls):
            vals = ", ".join(f"`{n} = {getattr(default, n)!r}`" for n in names)
            parts.append(f"| {group} | {vals} | {_markdown(text)} |")
    return "\n".join(parts) + "\n"


if __name__ == "__main__":      # writes docs/sqp_settings.md (write, then rename)
    import os
    import sys
    path = sys.argv[1] if len(sys.argv) > 1 else "docs/sqp_settings.md"
    with open(path + ".tmp", "w", encoding="utf-8") as f:
        f.write(settings_markdown())
    os.replace(path + ".tmp", path)
