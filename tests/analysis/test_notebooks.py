"""The analysis notebooks run top to bottom on reduced campaigns (nbclient) and draw figures;
importing ehadata never changes matplotlib's backend."""

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

from ehadata.analysis.studies import reduced_campaign_text

ROOT = Path(__file__).parents[2]
NOTEBOOKS = sorted((ROOT / "analysis").glob("*.ipynb"))
#: Reduced size of every study campaign in the tests, and diagnosers that apply to each of them.
STUDY_RUNS = "48"
STUDY_DIAGNOSERS = "fdtde-stored,pca,ndo-stored,nuio-stored"


def test_notebooks_are_output_free_in_git():
    assert {p.stem for p in NOTEBOOKS} == {"roc_comparison", "threshold_selection", "delay_vs_alpha_magnitude"}
    for p in NOTEBOOKS:
        nb = nbformat.read(p, as_version=4)
        assert all(not c.get("outputs") and c.get("execution_count") is None
                   for c in nb.cells if c.cell_type == "code"), p.name


@pytest.fixture(scope="module")
def study_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("studies")  # shared: each reduced campaign is generated once


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs_and_draws(path, study_dir, monkeypatch):
    monkeypatch.setenv("EHADATA_STUDY_RUNS", STUDY_RUNS)
    monkeypatch.setenv("EHADATA_STUDY_DIR", str(study_dir))
    monkeypatch.setenv("EHADATA_DIAGNOSERS", STUDY_DIAGNOSERS)
    monkeypatch.delenv("MPLBACKEND", raising=False)
    nb = nbformat.read(path, as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": str(path.parent)}}).execute()
    outputs = [o for c in nb.cells for o in c.get("outputs", [])]
    errors = [o for o in outputs if o.get("output_type") == "error"]
    assert not errors, errors[0].get("evalue") if errors else None
    assert any("image/png" in o.get("data", {}) for o in outputs), "no figure in the executed notebook"
    text = "".join(o.get("text", "") + "".join(o.get("data", {}).get("text/plain", "")) for o in outputs)
    assert "np.float64(" not in text and "Traceback" not in text


def test_importing_ehadata_keeps_the_matplotlib_backend():
    code = ("import matplotlib\n"
            "import ehadata, ehadata.analysis.plots, ehadata.analysis.studies, ehadata.cli\n"
            "print(matplotlib.get_backend())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "MPLBACKEND": "svg"})
    assert out.stdout.strip().lower() == "svg"


def test_a_reduced_campaign_differs_only_in_its_size():
    for name in ("mixed", "ch5_actuator", "ch6_sensor"):
        text = (ROOT / "generators" / f"{name}.toml").read_text()
        full, small = tomllib.loads(text), tomllib.loads(reduced_campaign_text(text, 30))
        assert small["campaign"].pop("runs") == 30 and small["campaign"].pop("runs_per_task") == 30
        full["campaign"].pop("runs")
        full["campaign"].pop("runs_per_task", None)
        assert small == full
