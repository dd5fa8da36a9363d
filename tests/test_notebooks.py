"""Every notebook in notebooks/ runs from top to bottom (reduced grids; ``--runslow``: the
paper's full grids) and writes its figures. The numbers the notebooks show are tested
elsewhere against independent references (tests/test_analysis.py,
tests/test_reproduction.py); here a notebook that raises, or writes no figure, fails."""
import glob
import os

import pytest

import nbclient  # noqa: E402  (the [notebooks] extra)
import nbformat  # noqa: E402

HERE = os.path.dirname(__file__)
NOTEBOOKS = sorted(glob.glob(os.path.join(HERE, "..", "notebooks", "*.ipynb")))


FIGURES = {"1_equations.ipynb": [], "2_manifold.ipynb": ["fig5_manifold.png"],
           "3_pwm_damping.ipynb": ["fig7_pwm_damping.png", "fig7_averaged.png"],
           "4_efficiency.ipynb": ["fig8_fig9_efficiency.png", "fig9_ledger.png"],
           "5_passive_swing.ipynb": ["fig_passive_swing.png"]}


def test_there_are_five_notebooks_and_their_figures_are_committed():
    assert [os.path.basename(p) for p in NOTEBOOKS] == sorted(FIGURES)
    for names in FIGURES.values():
        for name in names:
            assert os.path.getsize(os.path.join(HERE, "..", "notebooks", "figures", name)) > 5000


@pytest.mark.parametrize("path", NOTEBOOKS, ids=os.path.basename)
def test_notebook_runs_and_draws(path, tmp_path, monkeypatch, request):
    monkeypatch.setenv("BG_FIGURES", str(tmp_path))
    monkeypatch.setenv("BG_FULL_GRID", "1" if request.config.getoption("--runslow") else "0")
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=900, kernel_name="python3",
                                     resources={"metadata": {"path": os.path.dirname(path)}})
    client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors
    drawn = sorted(p.name for p in tmp_path.glob("*.png"))
    assert drawn == sorted(FIGURES[os.path.basename(path)])
    for name in drawn:
        assert (tmp_path / name).stat().st_size > 5000
    if os.path.basename(path) == "1_equations.ipynb":      # every derived form matches,
        text = "".join(o.get("data", {}).get("text/markdown", "")    # but eq. 10 as printed
                       for c in nb.cells for o in c.get("outputs", []))
        assert text.count("| yes |") == 15 and text.count("| **no** |") == 1
        mismatch = next(line for line in text.splitlines() if "| **no** |" in line)
        assert mismatch.startswith("| 10: Jeq domega/dt, as the paper prints it")
