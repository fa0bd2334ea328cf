"""missionsim in a real notebook: a notebook executed by nbclient on a kernel of this very
interpreter (a kernel spec written here pointing at ``sys.executable``, so that a virtual
environment's packages are the kernel's too).  A returned figure displays as an image, a user's
``plt.plot`` afterwards still does, pyplot's figures are not touched by missionsim's, and a
campaign's progress is one bar updated in place."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

from campaign_kit import TINY_SCENARIO, TWO_CASES, write_campaign  # noqa: E402

import missionsim  # noqa: E402

SOURCE = Path(missionsim.__file__).resolve().parents[1]


def execute(cells: list[str], tmp_path: Path) -> list[list[dict]]:
    """Run ``cells`` in a fresh kernel of ``sys.executable``; the outputs of each cell."""
    from jupyter_client.kernelspec import KernelSpecManager
    from jupyter_client.manager import KernelManager

    spec = tmp_path / "kernels" / "this-python"
    spec.mkdir(parents=True)
    path = os.pathsep.join([str(SOURCE), *filter(None, [os.environ.get("PYTHONPATH")])])
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "this python", "language": "python",
        "env": {"PYTHONPATH": path, "MPLBACKEND": "module://matplotlib_inline.backend_inline"}}))
    manager = KernelManager(kernel_name="this-python",
                            kernel_spec_manager=KernelSpecManager(kernel_dirs=[str(spec.parent)]))
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(c) for c in cells]
    # generous timeouts: on a loaded machine a kernel can take a minute to start
    nbclient.NotebookClient(nb, km=manager, timeout=600, startup_timeout=300, allow_errors=False,
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    return [list(cell.outputs) for cell in nb.cells]


def images(outputs: list[dict]) -> int:
    return sum("image/png" in o.get("data", {}) for o in outputs)


def text(outputs: list[dict]) -> str:
    return "".join(o.get("data", {}).get("text/plain", "") + o.get("text", "")
                   for o in outputs)


@pytest.fixture(scope="module")
def notebook(tmp_path_factory):
    folder = tmp_path_factory.mktemp("kernel")
    (folder / "tiny.toml").write_text(TINY_SCENARIO)
    campaign = write_campaign(folder, TWO_CASES, replications=6, maps=None)
    cells = [
        # 0: missionsim first, no pyplot yet
        "import missionsim\n"
        f"result = missionsim.run_mission(missionsim.load_scenario({str(folder / 'tiny.toml')!r}))",
        "result.plot()",  # 1
        "import matplotlib, matplotlib.pyplot as plt\nplt.plot([0, 1], [1, 0]);",  # 2
        "before = plt.get_fignums()\n"  # 3
        "figs = [result.plot(), result.plot_prognosis(), result.plot_calibration(),\n"
        "        result.plot_path().figure, result.plot_fault().figure]\n"
        "(before, plt.get_fignums())",
        "result.plot_prognosis()",  # 4
        "plt.plot([0, 1], [0, 1]);\nmatplotlib.get_backend()",  # 5
        # 6: a campaign: its progress is one output that updates in place
        f"runs = missionsim.run_campaign({str(campaign)!r}, workers=1, "
        f"out={str(folder / 'camp-out')!r})",
        f"runs = missionsim.run_campaign({str(campaign)!r}, workers=1, progress='rich', "
        f"out={str(folder / 'camp-rich')!r})",  # 7
        f"c = missionsim.load({str(folder / 'camp-out')!r})\nc.plot()",  # 8
        "(before, plt.get_fignums())",  # 9
    ]
    return execute(cells, folder)


def test_a_returned_figure_displays_before_pyplot_is_imported(notebook):
    assert images(notebook[1]) == 1
    assert notebook[1][0]["output_type"] == "execute_result"


def test_the_users_plots_still_show_and_pyplot_never_sees_missionsims_figures(notebook):
    assert images(notebook[2]) == 1, "a user's plt.plot after result.plot()"
    before, after = eval(text(notebook[3]))
    assert before == after == [], "five missionsim figures later pyplot holds none"
    assert images(notebook[3]) == 0, "nothing displayed that the cell did not return"
    assert images(notebook[4]) == 1
    assert images(notebook[5]) == 1 and "inline" in text(notebook[5])
    assert images(notebook[8]) == 1
    assert eval(text(notebook[9])) == ([], []), "a campaign's plot is not pyplot's either"


@pytest.mark.parametrize("cell", [6, 7], ids=["auto", "rich"])
def test_a_campaign_in_a_notebook_shows_one_bar_that_updates_in_place(notebook, cell):
    outputs = notebook[cell]
    bars = [o for o in outputs if o["output_type"] == "display_data"]
    assert len(bars) == 1, outputs
    assert "12/12 runs (100%)" in bars[0]["data"]["text/plain"]
    assert "<progress value='12' max='12'" in bars[0]["data"]["text/html"]
    streams = [o for o in outputs if o["output_type"] == "stream"]
    assert not [s for s in streams if "runs (" in s["text"] or "ipywidgets" in s["text"]]
