"""The README's headline findings are a copy of docs/findings.md's, which a fresh run reproduces
(the slow reproduce test in test_cli.py compares the regenerated file)."""

from pathlib import Path

import numpy as np
import pytest

from mjfuzzy.errors import ConfigError
from mjfuzzy.studies.findings import (
    BEGIN,
    END,
    HEADLINES,
    cycle_period,
    findings_body,
    headlines,
    readme_block,
    replace_readme_block,
)

ROOT = Path(__file__).resolve().parent.parent


def test_readme_quotes_docs_findings_headlines_verbatim():
    readme = readme_block((ROOT / "README.md").read_text())
    docs = findings_body((ROOT / "docs" / "findings.md").read_text())
    assert readme == headlines(docs)
    assert readme.count("\n- **") == len(HEADLINES) - 1  # four paragraphs, no more


def test_headlines_picks_by_title_and_names_a_missing_one():
    body = "- **Arm: no.** a\n\n- **Other.** b\n\n- **Pendulum: yes.** c\n"
    with pytest.raises(ConfigError, match="Condition"):
        headlines(body)
    full = body + "\n- **Condition (22) x.** d\n\n- **MuJoCo vs y.** e\n"
    assert headlines(full).splitlines()[0] == "- **Pendulum: yes.** c"


def test_readme_block_round_trip_and_missing_markers(tmp_path):
    p = tmp_path / "README.md"
    p.write_text(f"# x\n\n{BEGIN}\nold\n{END}\n\ntail\n")
    four = "".join(f"- {t} x.\n\n" for t in HEADLINES)
    replace_readme_block(p, four + "- **Not a headline.** y\n")
    assert readme_block(p.read_text()) == four.strip() + "\n"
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
