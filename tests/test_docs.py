"""The documentation: the README as a front door, and the site's generated reference.

What each test catches:

* a README grown back into a report (over 200 lines), or a README without the two
  quick-start commands CI and users run;
* a command-line reference that misses a command or an option ``--help`` shows (the
  generator walking the parser wrongly, or a command added outside it);
* key references that are not the table the readers check against;
* a link or a page that does not build (``mkdocs build --strict``: warnings are errors).
"""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

from mjfuzzy.cli import build_parser
from mjfuzzy.scenario.keys import keys_markdown

ROOT = Path(__file__).resolve().parent.parent


def _hooks():
    spec = importlib.util.spec_from_file_location("docs_hooks", ROOT / "docs" / "hooks.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_readme_is_a_front_door():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 200
    quick = text.split("## Quick start", 1)[1].split("```", 2)[1]
    commands = [line.split("#")[0].strip() for line in quick.splitlines()[1:] if line.strip()]
    assert commands == ["pip install . && mjfuzzy reproduce",
                        'pip install ".[test]" && pytest']


def _commands(parser, prefix=()):
    yield prefix, parser
    for action in parser._actions:
        if action.__class__.__name__ == "_SubParsersAction":
            for name, sub in action.choices.items():
                yield from _commands(sub, prefix + (name,))


def test_the_cli_reference_has_every_command_and_option_help_shows():
    page = _hooks().cli_markdown()
    seen = 0
    for names, parser in _commands(build_parser()):
        if names:
            assert f"`mjfuzzy {' '.join(names)}`" in page, names
        for line in parser.format_help().splitlines():
            # an option's invocation starts its line ("  -o OUT, --out OUT   help ...")
            m = re.match(r"^  (-\S.*?)(?:\s{2,}|$)", line)
            for flag in re.findall(r"(?<![\w-])--?[A-Za-z][\w-]*", m.group(1) if m else ""):
                assert f"`{flag}`" in page, (names, flag)
                seen += 1
    assert seen > 100  # the walk saw the options (a parser read wrongly would see few)


def test_the_key_pages_are_the_readers_tables():
    pages = _hooks().generated_pages()
    for kind, path in (("scenario", "reference/scenario-keys.md"),
                       ("sweep", "reference/sweep-keys.md")):
        assert keys_markdown(kind).strip() in pages[path]
    assert pages["changelog.md"] == (ROOT / "CHANGELOG.md").read_text()


def test_the_site_builds_with_warnings_as_errors(tmp_path):
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings")
    out = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir",
                          str(tmp_path / "site")], cwd=ROOT, capture_output=True, text=True,
                         env={**__import__("os").environ, "NO_MKDOCS_2_WARNING": "1"})
    assert out.returncode == 0, out.stderr[-3000:]
    assert (tmp_path / "site" / "reference" / "cli" / "index.html").exists()
