"""The README's findings are a copy of docs/findings.md, which a fresh run reproduces
(the slow reproduce test in test_cli.py compares the regenerated file)."""

from pathlib import Path

import numpy as np
import pytest

from mjfuzzy.errors import ConfigError
from mjfuzzy.studies.findings import (
    BEGIN,
    END,
    cycle_period,
    findings_body,
    readme_block,
    replace_readme_block,
)

ROOT = Path(__file__).resolve().parent.parent


def test_readme_quotes_docs_findings_verbatim():
    readme = readme_block((ROOT / "README.md").read_text())
    docs = findings_body((ROOT / "docs" / "findings.md").read_text())
    assert readme == docs


def test_readme_block_round_trip_and_missing_markers(tmp_path):
    p = tmp_path / "README.md"
    p.write_text(f"# x\n\n{BEGIN}\nold\n{END}\n\ntail\n")
    replace_readme_block(p, "- new finding\n")
    assert readme_block(p.read_text()) == "- new finding\n"
    assert p.read_text().endswith(f"{END}\n\ntail\n")
    with pytest.raises(ConfigError, match="no findings block"):
        readme_block("# a README without markers\n")


def test_cycle_period_finds_the_fundamental_not_a_harmonic():
    k = np.arange(300)
    # period 6 with a strong third harmonic (an FFT peak would say 3)
    x = np.sin(2 * np.pi * k / 6) + 3 * np.sin(2 * np.pi * k / 3)
    assert cycle_period(np.c_[x, np.cos(2 * np.pi * k / 6)]) == 6
    assert cycle_period(np.exp(-k / 50.0)) is None  # decays: no cycle
    assert cycle_period(np.ones(20)) == 1  # a fixed point repeats every step
