"""The 25 benchmark shapes (paper Sect. 4.1; model.md §3, validation.md §1), by the CLI."""

import csv
import json

import pytest

from peelshape.cli import main
from peelshape.studies.benchmark import CSV_COLUMNS

# docs/validation.md §1, paper Table 2 (c_p = c_c = 1): psi, ext, int, c
PAPER_ROWS = {
    ("V", "I"): (2.604, 1.141, 0.902, 1.212),
    ("III", "III"): (3.000, 1.000, 1.000, 1.000),
    ("V", "V"): (3.081, 0.697, 0.377, 0.788),
    ("I", "V"): (3.502, 0.815, 1.006, 0.788),
    ("I", "I"): (3.992, 1.682, 2.573, 1.212),
}
PAPER_TOP5 = [("V", "I"), ("IV", "I"), ("V", "II"), ("IV", "II"), ("V", "III")]
# docs/model.md §3: c_H, rows = width family, columns = height family I..V
PAPER_C_H = {
    "I": (23.3402, 23.6518, 25, 26.3482, 26.6598),
    "II": (23.6518, 23.8889, 25, 26.1111, 26.3482),
    "III": (25, 25, 25, 25, 25),
    "IV": (26.3482, 26.1111, 25, 23.8889, 23.6518),
    "V": (26.6598, 26.3482, 25, 23.6518, 23.3402),
}


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    assert main(["benchmark", "--out", str(out), "--workers", "2"]) == 0
    with open(out / "benchmark.csv") as f:
        rows = list(csv.DictReader(f))
    return out, rows


def test_csv_form(bench):
    out, rows = bench
    with open(out / "benchmark.csv") as f:
        assert f.readline().strip() == ",".join(CSV_COLUMNS)
    assert len(rows) == 25
    psi = [float(r["psi"]) for r in rows]
    assert psi == sorted(psi)
    meta = json.loads((out / "benchmark.json").read_text())
    assert meta["units"]["energy"] == "E*L0^3"
    for name in ("peel_force_middle.png", "peel_force_corners.png", "deformed_reference.png"):
        assert (out / name).stat().st_size > 10_000


def test_all_detach(bench):
    _, rows = bench
    assert all(r["status"] == "detached" for r in rows)
    # no spurious stuck-tip branch (docs/model.md §6): peak forces stay near the paper's range and
    # every strip lets go well before u_max
    assert max(float(r["P_max"]) for r in rows) < 12.0
    assert max(float(r["u_inf"]) for r in rows) < 100.0


def test_c_H_table(bench):
    _, rows = bench
    heights = ("I", "II", "III", "IV", "V")
    for r in rows:
        ref = PAPER_C_H[r["width"]][heights.index(r["height"])]
        assert float(r["c_H"]) == pytest.approx(ref, abs=5e-5)


def test_paper_rows(bench):
    _, rows = bench
    by = {(r["height"], r["width"]): r for r in rows}
    for key, (psi, ext, int_, c) in PAPER_ROWS.items():
        r = by[key]
        assert float(r["psi"]) == pytest.approx(psi, rel=0.015), key
        for col, ref in (("ext_norm", ext), ("int_norm", int_), ("c_norm", c)):
            assert float(r[col]) == pytest.approx(ref, rel=0.03), (key, col)
    ref = by[("III", "III")]
    assert float(ref["Pi_c"]) == pytest.approx(229.950, rel=1e-3)
    assert float(ref["Pi_ext"]) == pytest.approx(297.267, rel=0.02)
    assert float(ref["Pi_int_max"]) == pytest.approx(127.587, rel=0.02)


def test_ranking(bench):
    _, rows = bench
    order = [(r["height"], r["width"]) for r in rows]
    assert order[:5] == PAPER_TOP5
    assert order[-1] == ("I", "I")
