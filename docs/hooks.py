"""MkDocs hooks: the reference pages generated from the code at build time, so that they
cannot drift from it.

* ``reference/cli.md``: every command and option of ``mjfuzzy`` from its argparse parser
  (:func:`mjfuzzy.cli.build_parser`);
* ``reference/scenario-keys.md``, ``reference/sweep-keys.md``: every key of scenario files
  and sweep specs from the table their readers check against
  (:func:`mjfuzzy.scenario.keys.keys_markdown`);
* ``changelog.md``: the repository's ``CHANGELOG.md``.

``tests/test_docs.py`` compares the generated pages with ``--help`` and the readers.
"""

from __future__ import annotations

import argparse
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _cell(text) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def _expand(action: argparse.Action, parser: argparse.ArgumentParser) -> str:
    """An action's help with argparse's %-substitutions done, as ``--help`` shows it."""
    if not action.help:
        return ""
    formatter = parser._get_formatter()
    return formatter._expand_help(action)


def _options_table(parser: argparse.ArgumentParser) -> list[str]:
    out = []
    for group in parser._action_groups:
        actions = [a for a in group._group_actions if a.help is not argparse.SUPPRESS
                   and not isinstance(a, argparse._SubParsersAction)]
        if not actions:
            continue
        out += ["", f"*{group.title}*", "", "| option | argument | description |",
                "|---|---|---|"]
        for a in actions:
            flags = ", ".join(f"`{s}`" for s in a.option_strings) or f"`{a.dest}`"
            if a.nargs == 0:
                arg = ""
            elif a.choices:
                arg = "{" + ", ".join(str(c) for c in a.choices) + "}"
            else:
                arg = a.metavar or (a.dest.upper() if a.option_strings else "")
            out.append(f"| {flags} | {_cell(arg)} | {_cell(_expand(a, parser))} |")
    return out


def _subcommands(parser: argparse.ArgumentParser):
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            helps = {c.dest: c.help for c in a._choices_actions}
            for name, sub in a.choices.items():
                yield name, helps.get(name, ""), sub


def cli_markdown() -> str:
    """The command-line reference: each command's usage and options, from the parser."""
    from mjfuzzy.cli import build_parser

    top = build_parser()
    lines = ["# Command line", "",
             "Generated from the `mjfuzzy` argparse parser when the site is built; "
             "`mjfuzzy COMMAND --help` prints the same.", "", "```text",
             top.format_usage().strip(), "```", "", _cell(top.description or "")]
    lines += _options_table(top)

    def walk(prefix, parser, depth):
        for name, help_, sub in _subcommands(parser):
            full = f"{prefix} {name}"
            lines.extend(["", "#" * depth + f" `{full}`", "", _cell(help_ or ""), "",
                          "```text", sub.format_usage().strip(), "```"])
            if sub.description:
                lines.extend(["", _cell(sub.description)])
            lines.extend(_options_table(sub))
            walk(full, sub, min(depth + 1, 4))
    walk("mjfuzzy", top, 2)
    return "\n".join(lines) + "\n"


def keys_page(kind: str) -> str:
    from mjfuzzy.scenario.keys import keys_markdown

    title = {"scenario": "Scenario-file keys", "sweep": "Sweep-file keys"}[kind]
    return (f"# {title}\n\nGenerated when the site is built from the table the reader "
            f"checks every file against (`mjfuzzy/scenario/keys.py`): a key not listed "
            f"here is refused, with the keys it could have been.\n\n" + keys_markdown(kind))


def generated_pages() -> dict[str, str]:
    """``{path under docs/: markdown}`` of every generated page."""
    return {"reference/cli.md": cli_markdown(),
            "reference/scenario-keys.md": keys_page("scenario"),
            "reference/sweep-keys.md": keys_page("sweep"),
            "changelog.md": (ROOT / "CHANGELOG.md").read_text()}


def on_files(files, config):
    """Add the generated pages to the site (MkDocs >= 1.6)."""
    from mkdocs.structure.files import File

    for path, text in generated_pages().items():
        existing = files.get_file_from_path(path)
        if existing is not None:
            files.remove(existing)
        files.append(File.generated(config, path, content=text))
    return files
