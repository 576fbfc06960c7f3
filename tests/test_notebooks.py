"""Execute every notebook in ``notebooks/`` top to bottom in a kernel of this interpreter.

A notebook fails the test if any cell raises (the notebooks assert their own
physics claims: finite-difference checks, |dT| <= max_rate, agreement between
back-ends), if it runs past its time budget (a guard against hangs, not a
speed assertion), if it shows no inline figure, or if the committed file is
not the stripped output of ``notebooks/build.py`` for its source.
"""

from __future__ import annotations

import importlib.util
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")
from jupyter_client.kernelspec import KernelSpec, KernelSpecManager  # noqa: E402
from jupyter_client.manager import AsyncKernelManager  # noqa: E402
from traitlets import default  # noqa: E402

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
PATHS = sorted(NOTEBOOKS.glob("[0-9][0-9]_*.ipynb"))
#: Wall-clock budget per notebook (s).  Each notebook is written to finish in
#: well under a minute; the budget only stops a hung kernel from stalling CI.
BUDGET_S = 300.0
KERNEL_NAME = "taut-test-python"


class ThisInterpreterSpecs(KernelSpecManager):
    """Resolves every kernel name to an ipykernel run by ``sys.executable``.

    The installed ``python3`` spec says ``python -m ipykernel_launcher``, which
    resolves through PATH or a user-level spec to whatever Python is found
    there; the notebooks must run in the interpreter (venv) running pytest.
    """

    def get_kernel_spec(self, kernel_name: str) -> KernelSpec:
        return KernelSpec(argv=[sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
                          display_name=f"Python ({sys.executable})", language="python", env={})

    def find_kernel_specs(self) -> dict[str, str]:
        return {KERNEL_NAME: str(NOTEBOOKS)}


class ThisInterpreterKernel(AsyncKernelManager):
    """A kernel manager that looks kernel names up in :class:`ThisInterpreterSpecs`."""

    @default("kernel_spec_manager")
    def _kernel_spec_manager_default(self) -> KernelSpecManager:
        return ThisInterpreterSpecs()


def _load_builder():
    spec = importlib.util.spec_from_file_location("notebook_build", NOTEBOOKS / "build.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def execute(path: Path) -> tuple[nbformat.NotebookNode, float, str]:
    """Run the notebook with ``notebooks/`` as working directory; (notebook, seconds, kernel's sys.prefix)."""
    notebook = nbformat.read(path, as_version=4)
    probe = nbformat.v4.new_code_cell("import sys; print(sys.prefix)")
    notebook.cells.insert(0, probe)
    client = nbclient.NotebookClient(notebook, kernel_name=KERNEL_NAME, kernel_manager_class=ThisInterpreterKernel,
                                     timeout=BUDGET_S, allow_errors=False,
                                     resources={"metadata": {"path": str(NOTEBOOKS)}})
    start = time.perf_counter()
    with client.setup_kernel(cwd=str(NOTEBOOKS)):
        for index, cell in enumerate(notebook.cells):
            remaining = BUDGET_S - (time.perf_counter() - start)
            if remaining <= 0:
                pytest.fail(f"{path.name}: over its {BUDGET_S:.0f} s budget before cell {index}")
            client.timeout = int(remaining) + 1
            client.execute_cell(cell, index)
    elapsed = time.perf_counter() - start
    prefix = "".join(out.get("text", "") for out in notebook.cells[0].outputs).strip()
    return notebook, elapsed, prefix


def test_there_are_the_four_notebooks():
    assert [p.name for p in PATHS] == ["01_reproduce_oh2004.ipynb", "02_swap_backends.ipynb",
                                       "03_benchmarks.ipynb", "04_your_robot.ipynb"]


@pytest.mark.parametrize("path", PATHS, ids=[p.stem for p in PATHS])
def test_committed_notebook_is_stripped_build_of_its_source(path):
    builder = _load_builder()
    source = NOTEBOOKS / "src" / f"{path.stem}.py"
    assert source.is_file(), f"{path.name} has no source {source}"
    assert path.read_text() == builder.rendered(source), f"{path.name} is stale: run python notebooks/build.py"
    for cell in nbformat.read(path, as_version=4).cells:
        if cell.cell_type == "code":
            assert not cell.outputs and cell.execution_count is None, f"{path.name}: outputs not stripped"


@pytest.mark.parametrize("path", PATHS, ids=[p.stem for p in PATHS])
def test_notebook_runs_top_to_bottom(path, record_property):
    notebook, elapsed, prefix = execute(path)
    record_property("seconds", round(elapsed, 1))
    print(f"\n{path.name}: {elapsed:.1f} s")
    assert prefix == sys.prefix, f"kernel ran in {prefix!r}, not in this interpreter's {sys.prefix!r}"
    for index, cell in enumerate(notebook.cells):
        if cell.cell_type != "code":
            continue
        shown = cell.source.count("plt.show()")
        images = sum(1 for out in cell.outputs if "image/png" in out.get("data", {}))
        # A module that switches matplotlib to a non-interactive back-end would make figures vanish silently.
        assert images >= shown, f"{path.name}, cell {index}: {shown} figure(s) shown, {images} displayed inline"
    assert any("image/png" in out.get("data", {}) for cell in notebook.cells if cell.cell_type == "code"
               for out in cell.outputs), f"{path.name} showed no inline figure"
