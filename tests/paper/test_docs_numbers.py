"""The docs' generated numbers agree with the code (``benchmarks/docs_numbers.py``, quick
blocks: docs/hardware.md's rate-sweep tables), and a stale number is caught."""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def docs_numbers():
    spec = importlib.util.spec_from_file_location(
        "docs_numbers", ROOT / "benchmarks" / "docs_numbers.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_docs_rate_sweep_tables_are_the_commands_output(docs_numbers):
    stale = docs_numbers.run(write=False, full=False)
    assert stale == [], "rerun: python benchmarks/docs_numbers.py --write"
    text = (ROOT / "docs" / "hardware.md").read_text()
    assert text.count("<!-- numbers: rate-sweep -->") == 5


def test_a_stale_number_is_caught_and_rewritten(docs_numbers, tmp_path):
    text = (ROOT / "docs" / "hardware.md").read_text()
    block = text[text.index("<!-- numbers: rate-sweep -->") :]
    block = block[: block.index("<!-- /numbers -->") + len("<!-- /numbers -->")]
    # the settling column of the 100 Hz row of the first table, as it once was
    row = next(line for line in block.splitlines() if line.startswith("| 100 |"))
    cells = row.split("|")
    cells[3] = " 1.24 "
    doc = tmp_path / "doc.md"
    doc.write_text("intro\n\n" + block.replace(row, "|".join(cells)) + "\n")
    stale = docs_numbers.run(write=False, full=False, files=[doc])
    assert len(stale) == 1 and "rate-sweep (line 3)" in stale[0]
    docs_numbers.run(write=True, full=False, files=[doc])
    assert doc.read_text() == "intro\n\n" + block + "\n"


def test_settled_column_follows_method_section_7(docs_numbers):
    """Half the ripple against 0.01 rad(/s): 1.15 deg/s of ripple is the edge."""
    cell = docs_numbers._settled_cell
    base = ["100", "finished", "0.68", "5", "3", "0.009", "0, 0", "1e-05, 1e-05"]
    assert cell(base + ["1.14, 1.14"]) == "yes"
    assert cell(base + ["1.16, 0.5"]) == "no: x2 chatter"
    assert cell(["10", "diverged", "-", "1", "1", "1", "-", "-", "-"]) == "no: diverged"
    assert cell(base[:2] + ["-"] + base[3:] + ["0.1, 0.1"]) == "no: angles"
