"""The CSV files of a run (``log.csv``, ``evaluations.csv``, ``front.csv``,
``best_design.csv``): written, appended and read here only.

Form: optional ``#`` comment lines (the units), one line of column names, then one line per
row; floats at full precision (``repr``), missing values empty. Readers skip the comment lines.
Plain :mod:`csv` and the atomic write of :mod:`.checkpoint`, so the plotting layer reads the
files without importing the simulator.
"""

from __future__ import annotations

import csv
import io

from .checkpoint import write_text_atomic

__all__ = ["csv_line", "write_csv", "append_csv", "csv_rows"]


def csv_line(values):
    """One CSV line of ``values`` (floats by ``repr``, None empty), newline included."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(
        ["" if v is None else (repr(float(v)) if isinstance(v, float) else v) for v in values])
    return buf.getvalue()


def write_csv(path, comment, columns, rows):
    """Write ``rows`` (dicts) under ``columns`` atomically, after the comment line if any."""
    text = (comment + "\n" if comment else "") + csv_line(columns) + "".join(
        csv_line([r.get(c) for c in columns]) for r in rows)
    write_text_atomic(path, text)


def append_csv(path, columns, rows):
    """Append ``rows`` (dicts) to a file written by :func:`write_csv` with these columns."""
    with open(path, "a") as f:
        f.write("".join(csv_line([r.get(c) for c in columns]) for r in rows))
        f.flush()


def csv_rows(path):
    """The rows of a run's CSV (``#`` comment lines skipped), as dicts, lazily; a UTF-8 byte
    order mark (spreadsheet exports) and spaces around the column names are ignored."""
    with open(path, encoding="utf-8-sig") as f:
        reader = csv.DictReader(line for line in f if not line.startswith("#"))
        for row in reader:
            yield {(k.strip() if isinstance(k, str) else k): v for k, v in row.items()}
