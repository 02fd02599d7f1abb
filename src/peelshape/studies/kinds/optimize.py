"""Kind ``optimize``: one run in ``out`` (its files: :mod:`peelshape.studies.kinds`)."""

from __future__ import annotations

from ..loop import run_optimisation, spec_from

#: Peels go to the context's runner (process pool or Dask).
USES_RUNNER = True


def run(cfg, out, context):
    """One optimisation run of ``cfg`` into ``out``; returns its summary."""
    spec = spec_from(cfg, label=cfg["name"], source=context.source, quick=context.quick)
    return run_optimisation(spec, out, context)
