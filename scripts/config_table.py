"""Rewrite the registry table of docs/config.md from impulse_sweep/params.py.

    .venv/bin/python scripts/config_table.py

tests/test_registry.py fails until the table in the docs equals the registry's.
"""

from pathlib import Path

from impulse_sweep.params import docs_table

BEGIN, END = "<!-- registry table: begin -->\n", "\n<!-- registry table: end -->"

path = Path(__file__).resolve().parents[1] / "docs" / "config.md"
text = path.read_text()
start, stop = text.index(BEGIN) + len(BEGIN), text.index(END)
path.write_text(text[:start] + docs_table() + text[stop:])
print(f"{path}: registry table rewritten")
