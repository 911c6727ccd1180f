"""docs/limits.md stays true: its limits table is the registry's (every area's limits)."""

from __future__ import annotations

import re
from pathlib import Path

from lumifolia import limits

DOC = Path(__file__).resolve().parents[2] / "docs" / "limits.md"
MACHINE_DEPENDENT = {"prt_memory_mb"}  # default computed from this machine's memory


def _doc_rows() -> dict[str, str]:
    text = DOC.read_text()
    block = text[text.index("<!-- limits:begin") : text.index("<!-- limits:end")]
    return {m.group(1): m.group(0) for m in re.finditer(r"^\| `(\w+)` \|.*$", block, re.M)}


def test_every_limit_is_documented_with_its_default_and_how_to_raise_it():
    registry = limits.registry(complete=True)
    rows = _doc_rows()
    assert set(rows) == set(registry), "regenerate the table: python -m lumifolia.limits"
    generated = {
        m.group(1): m.group(0)
        for m in re.finditer(r"^\| `(\w+)` \|.*$", limits.markdown_table(registry), re.M)
    }
    for name, lim in registry.items():
        assert limits.env_var(name) in rows[name] and lim.what in rows[name]
        if name not in MACHINE_DEPENDENT:
            assert rows[name] == generated[name]


def test_the_case_table_names_every_corpus_class():
    text = DOC.read_text()
    for words in (
        "missing",
        "truncated",
        "wrong file type",
        "NaN/Inf",
        "huge size",
        "outside the model",
        "read-only, full",
        "damaged cache entry",
        "--json",
    ):
        assert words in text, words
