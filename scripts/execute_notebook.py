"""Execute ``notebooks/analysis.ipynb`` on a sweep and write the notebook with its outputs.

Usage::

    python scripts/execute_notebook.py results/study_b [--out results/study_b/report/analysis.ipynb]

The notebook in ``notebooks/`` stays without outputs (the tests check that); the executed copy
is written beside the sweep's report, so the figures and tables it shows are the committed runs'.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import nbclient
import nbformat

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "analysis.ipynb"


def execute(notebook, sweep: Path, timeout: int = 600):
    """Run ``notebook`` (an ``nbformat`` notebook, in place) from ``notebooks/`` with
    ``MORPH_RL_SWEEP_DIR`` set to ``sweep`` for its kernel only; returns it."""
    before = os.environ.get("MORPH_RL_SWEEP_DIR")
    os.environ["MORPH_RL_SWEEP_DIR"] = str(sweep)  # the kernel inherits it when it starts
    try:
        client = nbclient.NotebookClient(
            notebook,
            timeout=timeout,
            kernel_name="python3",
            resources={"metadata": {"path": str(NOTEBOOK.parent)}},
        )
        client.execute()
    finally:
        if before is None:
            os.environ.pop("MORPH_RL_SWEEP_DIR", None)
        else:
            os.environ["MORPH_RL_SWEEP_DIR"] = before
    return notebook


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep", type=Path, help="a sweep or run directory, or a folder above them")
    parser.add_argument(
        "--out", type=Path, default=None, help="default: <sweep>/report/analysis.ipynb"
    )
    args = parser.parse_args(argv)
    if not args.sweep.is_dir():
        parser.error(f"sweep {str(args.sweep)!r} is not a directory; expected a sweep directory")
    out = args.out or args.sweep / "report" / "analysis.ipynb"
    notebook = execute(nbformat.read(NOTEBOOK, as_version=4), args.sweep.resolve())
    # the sweep as the reader's clone names it, not as this machine does
    for cell in notebook.cells:
        for output in cell.get("outputs", []):
            if "text" in output:
                output["text"] = output["text"].replace(str(args.sweep.resolve()), str(args.sweep))
    out.parent.mkdir(parents=True, exist_ok=True)
    nbformat.write(notebook, out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
