"""What the output files carry and how they are written: the provenance of a run, file modes
that follow the umask."""

from __future__ import annotations

import importlib.util
import json
import os
import stat

import pandas as pd
import pytest
from campaign_kit import TINY_SCENARIO, TWO_CASES, write_campaign

from missionsim.cli import main
from missionsim.provenance import missionsim_version


def test_summary_json_says_which_versions_made_it(tmp_path):
    sc = tmp_path / "s.toml"
    extra = ""
    if importlib.util.find_spec("missionsim_ukf") is not None:
        extra = '[prognosis]\nmethod = "ukf"\n'
    sc.write_text(TINY_SCENARIO + extra)
    assert main(["run", str(sc), "--out", str(tmp_path / "out")]) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    prov = summary["provenance"]
    assert prov["missionsim"] == missionsim_version()
    assert prov["plugins"]["missionsim.health.paris"] == "built-in"
    if extra:
        assert prov["plugins"]["missionsim_ukf"] == "missionsim-ukf 0.1.0"
    assert list(summary)[-2:] == ["provenance", "config"]


def test_campaign_json_says_which_versions_made_it(tmp_path):
    path = write_campaign(tmp_path, TWO_CASES, replications=1, maps=None)
    out = tmp_path / "out"
    assert main(["campaign", str(path), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    prov = json.loads((out / "campaign.json").read_text())["provenance"]
    assert prov["missionsim"] == missionsim_version()
    assert {"missionsim.health.paris", "missionsim.health.ekf"} <= set(prov["plugins"])


@pytest.mark.parametrize("umask,mode", [(0o022, 0o644), (0o027, 0o640)])
def test_output_files_follow_the_umask(tmp_path, umask, mode):
    sc = tmp_path / "s.toml"
    sc.write_text(TINY_SCENARIO)
    old = os.umask(umask)
    try:
        assert main(["run", str(sc), "--out", str(tmp_path / "m")]) == 0
        assert main(["report", str(tmp_path / "m")]) == 0
    finally:
        os.umask(old)
    files = [p for p in (tmp_path / "m").rglob("*") if p.is_file()]
    assert {p.name for p in files} >= {"summary.json", "steps.parquet", "plans.parquet",
                                       "index.html", "mission.png"}
    for p in files:
        assert stat.S_IMODE(p.stat().st_mode) == mode, p


def test_api_errors_name_the_api_arguments(tmp_path):
    """From Python a full folder says resume=True / force=True; from the command line --resume
    and --force."""
    import missionsim
    from missionsim.errors import MissionsimError

    path = write_campaign(tmp_path, TWO_CASES, replications=1, maps=None)
    out = tmp_path / "out"
    missionsim.run_campaign(path, workers=1, out=out, progress="quiet")
    with pytest.raises(MissionsimError) as err:
        missionsim.run_campaign(path, workers=1, out=out, progress="quiet")
    assert "resume=True" in str(err.value) and "force=True" in str(err.value)
    assert "--resume" not in str(err.value)


def test_cli_errors_name_the_options(tmp_path, capsys):
    path = write_campaign(tmp_path, TWO_CASES, replications=1, maps=None)
    out = tmp_path / "out"
    assert main(["campaign", str(path), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    capsys.readouterr()
    assert main(["campaign", str(path), "--out", str(out), "--workers", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--resume" in err and "--force" in err and "resume=True" not in err


def test_an_archived_campaign_reruns_as_it_is(tmp_path):
    """The campaign.toml and scenario.toml a campaign folder keeps (with its map file copied
    beside them) run again, from the folder, to the same table; --set overrides included."""
    from campaign_kit import comparable

    import missionsim
    from missionsim.world.grid import grid_for, write_csv_grid

    inputs = tmp_path / "inputs"
    inputs.mkdir()
    sc = missionsim.load_scenario({"map": {"width": 9, "height": 7, "seed": 2},
                                   "vehicle": {"start": [0, 0], "goal": [9, 7]}})
    write_csv_grid(grid_for(sc), inputs / "terrain.csv")
    (inputs / "base.toml").write_text('name = "b"\n[map]\nfile = "terrain.csv"\n'
                                      '[vehicle]\nstart = [0, 0]\ngoal = [9, 7]\n'
                                      '[fault]\ncritical = 10000.0\n')
    (inputs / "camp.toml").write_text('name = "arch"\n# the base, next to this file\n'
                                      'scenario = "base.toml"\nreplications = 2\nseed = 3\n'
                                      + TWO_CASES)
    first = tmp_path / "first"
    assert main(["campaign", str(inputs / "camp.toml"), "--out", str(first), "--workers", "1",
                 "--quiet", "--set", "vehicle.sensor_range=2"]) == 0
    assert (first / "map.csv").read_text() == (inputs / "terrain.csv").read_text()
    assert 'scenario = "scenario.toml"' in (first / "campaign.toml").read_text()
    assert "# the base, next to this file" in (first / "campaign.toml").read_text()
    moved = tmp_path / "moved"
    moved.mkdir()
    for name in ("campaign.toml", "scenario.toml", "map.csv"):  # the archive, anywhere
        (moved / name).write_bytes((first / name).read_bytes())
    again = tmp_path / "again"
    assert main(["campaign", str(moved / "campaign.toml"), "--out", str(again), "--workers",
                 "1", "--quiet"]) == 0
    a = pd.read_parquet(first / "runs.parquet")
    b = pd.read_parquet(again / "runs.parquet")
    pd.testing.assert_frame_equal(comparable(a), comparable(b), check_exact=True)
