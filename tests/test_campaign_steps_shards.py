"""The steps of a campaign in shards (missionsim.campaign.steps): a steps shard per record
shard, committed by the same index entry, checked on resume and read in run order.

The oracle is the fault campaign run with ``--steps`` without shards (a steps file per run,
today's layout): its steps dataset read by pandas.  Shards here hold 3 runs (``SHARD_RUNS``),
so the campaign of 8 runs publishes two shards with their steps shards and keeps two records
(and their steps files) in ``runs/`` and ``steps/``.
"""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from campaign_kit import TESTS
from fault_kit import assert_same_table, cli, copy_folder, entries, env, resume, shard_campaign

from missionsim.campaign import execute_campaign
from missionsim.campaign.store import clear_owned, read_steps
from missionsim.outputs import file_digest


@pytest.fixture(scope="module")
def steps_reference(fault_inputs, fault_reference, tmp_path_factory):
    """The fault campaign with --steps, a steps file per run: its folder and its steps dataset
    (pandas over the folder: the files in name order, which is run order)."""
    out = tmp_path_factory.mktemp("steps-reference") / "out"
    done = execute_campaign(fault_inputs, workers=2, out=out, steps=True, progress="quiet")
    assert_same_table(done.out, fault_reference[1])
    return done.out, pd.read_parquet(done.out / "steps")


def _driver(point, path, out, *extra):
    return shard_campaign(point, path, out, "--steps", *extra)


@pytest.fixture(scope="module")
def sharded_steps(fault_inputs, fault_reference, tmp_path_factory):
    """The fault campaign with --steps and shards of 3 runs (in a subprocess): its folder."""
    out = tmp_path_factory.mktemp("sharded-steps") / "out"
    proc = _driver("none", fault_inputs, out)
    assert proc.returncode == 0, proc.stderr
    return out


def assert_same_steps(out, reference):
    """``read_steps`` of ``out`` is the reference steps exactly, and so is pandas' read of the
    ``steps/`` dataset once sorted by run (every file of it has the steps columns)."""
    pd.testing.assert_frame_equal(read_steps(out), reference)
    dataset = pd.read_parquet(out / "steps")
    dataset = dataset.sort_values("run", kind="stable", ignore_index=True)
    pd.testing.assert_frame_equal(dataset, reference)


def test_a_sharded_campaign_keeps_its_steps_in_steps_shards(sharded_steps, steps_reference,
                                                            fault_inputs, fault_reference,
                                                            tmp_path, capsys, small_shards):
    assert entries(sharded_steps / "shards") == ["000000.parquet", "000001.parquet",
                                                  "index.json"]
    loose = [name.replace(".json", ".parquet") for name in entries(sharded_steps / "runs")]
    assert len(loose) == 2
    assert entries(sharded_steps / "steps") == [*loose, "shard-000000.parquet",
                                                 "shard-000001.parquet"]
    index = json.loads((sharded_steps / "shards" / "index.json").read_text())
    for entry in index["shards"]:
        sub = entry["steps"]
        path = sharded_steps / "steps" / sub["name"]
        assert sub["sha256"] == file_digest(path) and sub["bytes"] == path.stat().st_size
        runs = pq.read_table(sharded_steps / "shards" / entry["name"]).column("run").to_pylist()
        steps = pq.read_table(path).column("run").to_pylist()
        assert sorted(set(steps)) == runs == sorted(runs) and sub["rows"] == len(steps)
    assert_same_table(sharded_steps, fault_reference[1])
    assert_same_steps(sharded_steps, steps_reference[1])
    out = copy_folder(sharded_steps, tmp_path / "out")
    code, stdout, err = resume(capsys, fault_inputs, out)
    assert code == 0 and err == "" and "(0 runs run now)" in stdout
    assert_same_steps(out, steps_reference[1])


# ---- kills during a publication ---------------------------------------------------------------

@pytest.mark.parametrize("point,left", [
    ("mid-shard", []),  # the steps shard's temp file, half written
    ("after-steps-shard", ["shard-000000.parquet"]),  # the steps shard, no record shard
    ("before-index", ["shard-000000.parquet"]),  # both shards in place, not committed
])
def test_a_kill_during_a_publication_with_steps_then_resume(
        fault_inputs, fault_reference, steps_reference, tmp_path, capsys, small_shards, point,
        left):
    """Whatever a kill leaves of a publication before its commit goes without a word on
    resume, and its runs run again: steps and rows are the uninterrupted campaign's."""
    out = tmp_path / "out"
    proc = _driver(point, fault_inputs, out)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    found = entries(out / "steps")
    assert [n for n in found if not n.endswith(".tmp")] == left
    if point == "mid-shard":
        assert len(found) == 1 and found[0].startswith(".shard-000000.parquet.")
    assert entries(out / "shards") == (["000000.parquet"] if point == "before-index" else [])
    code, stdout, err = resume(capsys, fault_inputs, out)
    assert code == 0 and err == "", err
    assert "(8 runs run now)" in stdout
    assert_same_table(out, fault_reference[1])
    assert_same_steps(out, steps_reference[1])
    assert not (out / "set-aside").exists()


def test_a_kill_after_the_commit_before_the_steps_files_are_removed(
        fault_inputs, fault_reference, steps_reference, tmp_path, capsys, small_shards):
    """A folder of today's layout (a steps file per run, no shards) packs its records and
    steps files as it resumes; a kill after the first commit leaves records and steps files
    that the shard and its steps shard also hold: the next resume removes them, runs nothing."""
    out = copy_folder(steps_reference[0], tmp_path / "out")
    proc = subprocess.run([sys.executable, str(TESTS / "shard_driver.py"), "before-cleanup",
                           "campaign", str(fault_inputs), "--out", str(out), "--resume",
                           "--quiet"], capture_output=True, text=True, timeout=180, env=env())
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    assert entries(out / "shards") == ["000000.parquet", "index.json"]
    assert len(entries(out / "steps")) == 8 + 1  # packed and committed, still a file each
    code, stdout, err = resume(capsys, fault_inputs, out)
    assert code == 0 and err == "" and "(0 runs run now)" in stdout
    assert entries(out / "runs") == ["000006.json", "000007.json"]
    assert entries(out / "steps") == ["000006.parquet", "000007.parquet",
                                       "shard-000000.parquet", "shard-000001.parquet"]
    assert_same_table(out, fault_reference[1])
    assert_same_steps(out, steps_reference[1])


# ---- steps shards and index entries that cannot be trusted ------------------------------------

def _copy(s, src, dst):
    shutil.copyfile(s / src, s / dst)


def _edit_steps_entry(out, change):
    path = out / "shards" / "index.json"
    data = json.loads(path.read_text())
    change(data["shards"][1]["steps"])
    path.write_text(json.dumps(data))


def _forge(s):
    """Steps shard 1 rewritten with an edited value, everything else as it was."""
    table = pq.read_table(s / "shard-000001.parquet")
    i = table.column_names.index("fault_true")
    edited = pa.array([v + 1 for v in table.column(i).to_pylist()])
    pq.write_table(table.set_column(i, "fault_true", edited), s / "shard-000001.parquet")


def _another_shards_steps_rehashed(out):
    """Steps shard 0 over steps shard 1, with the index entry made to match its bytes: only
    its runs disagree with the record shard's."""
    s = out / "steps"
    _copy(s, "shard-000000.parquet", "shard-000001.parquet")
    path = s / "shard-000001.parquet"
    _edit_steps_entry(out, lambda e: e.update(sha256=file_digest(path),
                                              bytes=path.stat().st_size,
                                              rows=pq.read_metadata(path).num_rows))


STEPS_DAMAGE = {  # what is done to the folder -> what a line says, how many runs run again
    "a steps shard duplicated": (
        lambda o: _copy(o / "steps", "shard-000000.parquet", "shard-000005.parquet"),
        "shard-000005.parquet: is not a steps shard the index names", 0),
    "a steps shard duplicated under the next name": (
        lambda o: _copy(o / "steps", "shard-000001.parquet", "shard-000002.parquet"),
        "shard-000002.parquet: is not a steps shard the index names", 0),
    "a steps shard truncated": (lambda o: (o / "steps" / "shard-000001.parquet").write_bytes(
        (o / "steps" / "shard-000001.parquet").read_bytes()[:300]), "its SHA-256 differs", 3),
    "a steps shard forged": (lambda o: _forge(o / "steps"), "its SHA-256 differs", 3),
    "a steps shard copied over another": (
        lambda o: _copy(o / "steps", "shard-000000.parquet", "shard-000001.parquet"),
        "its SHA-256 differs", 3),
    "a steps shard missing": (lambda o: (o / "steps" / "shard-000001.parquet").unlink(),
                              "has no steps shard (steps/shard-000001.parquet)", 3),
    "the index's steps row count disagrees": (
        lambda o: _edit_steps_entry(o, lambda e: e.update(rows=e["rows"] + 1)),
        "rows, but the index says", 3),
    "the index's steps digest disagrees": (
        lambda o: _edit_steps_entry(o, lambda e: e.update(sha256="0" * 64)),
        "its SHA-256 differs", 3),
    "the index names another shard's steps": (
        _another_shards_steps_rehashed, "the steps of run", 3),
}


@pytest.mark.parametrize("kind", sorted(STEPS_DAMAGE))
def test_a_steps_shard_that_cannot_be_trusted_is_set_aside_with_its_runs(
        sharded_steps, fault_inputs, fault_reference, steps_reference, tmp_path, capsys,
        small_shards, kind):
    out = copy_folder(sharded_steps, tmp_path / "out")
    damage, says, rerun = STEPS_DAMAGE[kind]
    damage(out)
    code, stdout, err = resume(capsys, fault_inputs, out)
    assert code == 0, err
    lines = err.strip().splitlines()
    assert "Traceback" not in err and any(says in line for line in lines), err
    assert all(line.startswith("missionsim: ") for line in lines)
    assert f"({rerun} runs run now)" in stdout
    assert_same_table(out, fault_reference[1])
    assert_same_steps(out, steps_reference[1])
    if "missing" not in kind:
        assert (out / "set-aside" / "steps").is_dir()
    if rerun:  # the record shard goes with its steps shard
        assert "000001.parquet" in entries(out / "set-aside" / "shards")
    code, stdout, err = resume(capsys, fault_inputs, out)  # and then it is whole again
    assert code == 0 and err == "" and "(0 runs run now)" in stdout
    clear_owned(out)  # what --force removes: steps shards and what was set aside too
    assert {p.name for p in out.iterdir()} <= {".missionsim.lock"}


# ---- workers, executors, the layout of today ----------------------------------------------------

@pytest.mark.parametrize("workers,executor", [(1, "process"), (2, "dask")])
def test_workers_and_dask_give_the_steps_of_the_reference(
        sharded_steps, fault_inputs, steps_reference, tmp_path, capsys, small_shards, workers,
        executor):
    if executor == "dask":
        pytest.importorskip("distributed")
    out = tmp_path / "out"
    code, _, err = cli(capsys, "campaign", fault_inputs, "--out", out, "--workers", workers,
                       "--executor", executor, "--quiet", "--steps")
    assert code == 0, err
    assert "shard-000001.parquet" in entries(out / "steps")
    assert_same_steps(out, steps_reference[1])
    pd.testing.assert_frame_equal(read_steps(out), read_steps(sharded_steps))  # 2 workers


def test_a_folder_of_steps_files_beside_shards_is_read_and_resumes(
        fault_inputs, fault_reference, steps_reference, tmp_path, capsys, small_shards):
    """The layout of the store before steps shards: shards without steps shards, a steps file
    per run named by its row's digest.  It resumes as a no-op, reads as the reference, and a
    damaged steps file of a packed run reruns that run (its new steps are a file)."""
    out = tmp_path / "out"
    proc = _driver("per-run-steps", fault_inputs, out)
    assert proc.returncode == 0, proc.stderr
    index = json.loads((out / "shards" / "index.json").read_text())
    assert len(index["shards"]) == 2 and not any("steps" in e for e in index["shards"])
    assert len(entries(out / "steps")) == 8
    assert_same_steps(out, steps_reference[1])
    code, stdout, err = resume(capsys, fault_inputs, out)
    assert code == 0 and err == "" and "(0 runs run now)" in stdout
    packed = pq.read_table(out / "shards" / "000000.parquet").column("run").to_pylist()[0]
    (out / "steps" / f"{packed:06d}.parquet").write_bytes(b"not parquet")
    code, stdout, err = resume(capsys, fault_inputs, out)
    assert code == 0 and "(1 runs run now)" in stdout, err
    assert f"run {packed} has a steps file that cannot be read" in err
    assert_same_table(out, fault_reference[1])
    assert_same_steps(out, steps_reference[1])


def test_the_report_draws_the_fault_trajectories_from_steps_shards(sharded_steps, tmp_path):
    from missionsim.report import make_report

    out = copy_folder(sharded_steps, tmp_path / "out")
    report = make_report(out)
    assert out / "figures" / "fault_trajectories.png" in report.figures
