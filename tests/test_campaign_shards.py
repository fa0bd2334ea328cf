"""The shards of a campaign folder (missionsim.campaign.shards, .assembly): records packed into
parquet files with an index, checked on resume, streamed into runs.parquet.

The oracle of every table is the campaign run without shards (the fault-injection tests'
reference folder, one record per file) and ``runs_frame`` over the same records in memory.
Shards here hold 3 runs (``SHARD_RUNS``), so the campaign of 8 runs packs two and keeps two
records in ``runs/``.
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
from campaign_kit import TESTS, assert_same_rows
from fault_kit import (
    N_RUNS,
    assert_same_table,
    cli,
    copy_folder,
    entries,
    env,
    resume,
    shard_campaign,
)

from missionsim.campaign import assembly, shards
from missionsim.campaign.records import seal
from missionsim.campaign.store import MANIFEST, MARKER, runs_frame


@pytest.fixture(scope="module")
def sharded(fault_inputs, fault_reference, tmp_path_factory):
    """The fault campaign written with shards of 3 runs (in a subprocess): its folder."""
    out = tmp_path_factory.mktemp("sharded") / "out"
    proc = shard_campaign("none", fault_inputs, out)
    assert proc.returncode == 0, proc.stderr
    return out


def test_a_sharded_campaign_has_the_reference_rows_and_resumes_as_a_no_op(
        sharded, fault_inputs, fault_reference, tmp_path, capsys, small_shards):
    assert entries(sharded / "shards") == ["000000.parquet", "000001.parquet", "index.json"]
    index = json.loads((sharded / "shards" / "index.json").read_text())
    assert [e["rows"] for e in index["shards"]] == [3, 3]
    packed = set(pq.read_table(sharded / "shards" / "000000.parquet").column("run").to_pylist())
    packed |= set(pq.read_table(sharded / "shards" / "000001.parquet").column("run").to_pylist())
    loose = {int(name[:6]) for name in entries(sharded / "runs")}
    assert len(packed) == 6 and len(loose) == 2 and packed | loose == set(range(N_RUNS))
    assert json.loads((sharded / MANIFEST).read_text())["format"] == 4
    assert_same_table(sharded, fault_reference[1])
    out = copy_folder(sharded, tmp_path / "out")
    code, stdout, err = resume(capsys, fault_inputs, out)
    assert code == 0 and err == "" and "(0 runs run now)" in stdout
    assert_same_table(out, fault_reference[1])


# ---- kills during a publication ---------------------------------------------------------------

@pytest.mark.parametrize("point", ["mid-shard", "before-index"])
def test_a_kill_during_a_shards_publication_then_resume(fault_inputs, fault_reference, tmp_path,
                                                        capsys, small_shards, point):
    """mid-shard: the shard truncated mid-write (its temp file); before-index: the shard in
    place, not committed.  Either is gone without a word on resume, and its runs run again."""
    out = tmp_path / "out"
    proc = shard_campaign(point, fault_inputs, out)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    left = entries(out / "shards")
    assert (left == ["000000.parquet"]) if point == "before-index" else (
        len(left) == 1 and left[0].startswith(".000000.parquet.") and left[0].endswith(".tmp"))
    code, stdout, err = resume(capsys, fault_inputs, out)
    assert code == 0 and err == "", err
    assert "(8 runs run now)" in stdout
    assert_same_table(out, fault_reference[1])
    assert not (out / "set-aside").exists()


def _as_format_3(out):
    """The folder as today's missionsim without shards wrote it (format 3)."""
    manifest = json.loads((out / MANIFEST).read_text())
    (out / MANIFEST).write_text(json.dumps({**manifest, "format": 3}, indent=2) + "\n")
    marker = json.loads((out / MARKER).read_text())
    marker.update(format=3, writes=[w for w in marker["writes"] if w != "shards"])
    (out / MARKER).write_text(json.dumps(marker) + "\n")


def test_a_folder_of_format_3_is_packed_as_it_resumes(fault_inputs, fault_reference, tmp_path,
                                                      capsys, small_shards):
    out = copy_folder(fault_reference[0], tmp_path / "out")
    _as_format_3(out)
    code, stdout, err = resume(capsys, fault_inputs, out)
    assert code == 0 and err == "" and "(0 runs run now)" in stdout
    assert entries(out / "shards") == ["000000.parquet", "000001.parquet", "index.json"]
    assert entries(out / "runs") == ["000006.json", "000007.json"]
    assert json.loads((out / MANIFEST).read_text())["format"] == 4
    assert "shards" in json.loads((out / MARKER).read_text())["writes"]
    assert_same_table(out, fault_reference[1])
    code, _, err = cli(capsys, "campaign", fault_inputs, "--out", out, "--force", "--quiet")
    assert code == 0 and err == ""  # --force clears the shards it wrote


def test_a_kill_after_the_commit_before_the_records_are_removed(fault_inputs, fault_reference,
                                                                tmp_path, capsys, small_shards):
    out = copy_folder(fault_reference[0], tmp_path / "out")
    _as_format_3(out)
    proc = subprocess.run([sys.executable, str(TESTS / "shard_driver.py"), "before-cleanup",
                           "campaign", str(fault_inputs), "--out", str(out), "--resume",
                           "--quiet"], capture_output=True, text=True, timeout=180, env=env())
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    assert entries(out / "shards") == ["000000.parquet", "index.json"]
    assert len(entries(out / "runs")) == N_RUNS  # packed and committed, still in runs/
    code, stdout, err = resume(capsys, fault_inputs, out)
    assert code == 0 and err == "" and "(0 runs run now)" in stdout
    assert entries(out / "runs") == ["000006.json", "000007.json"]
    index = json.loads((out / "shards" / "index.json").read_text())
    assert sum(e["rows"] for e in index["shards"]) == 6  # each run packed once
    assert_same_table(out, fault_reference[1])


# ---- shards and an index that cannot be trusted -----------------------------------------------

def _copy(r, src, dst):
    shutil.copyfile(r / src, r / dst)


def _edit_index(r, change):
    data = json.loads((r / "index.json").read_text())
    change(data)
    (r / "index.json").write_text(json.dumps(data))


def _forge(r):
    """Shard 1 rewritten with an edited value, everything else as it was."""
    table = pq.read_table(r / "000001.parquet")
    i = table.column_names.index("s:path_length")
    edited = pa.array([v + 1 for v in table.column(i).to_pylist()])
    pq.write_table(table.set_column(i, "s:path_length", edited), r / "000001.parquet")


SHARD_DAMAGE = {  # what is done to shards/ -> what the line says, and how many runs run again
    "a shard duplicated": (lambda r: _copy(r, "000000.parquet", "000005.parquet"),
                           "000005.parquet: is not a shard the index names", 0),
    "a shard duplicated under the next name": (
        lambda r: _copy(r, "000001.parquet", "000002.parquet"),
        "000002.parquet: is not a shard the index names", 0),
    "a shard truncated": (lambda r: (r / "000001.parquet").write_bytes(
        (r / "000001.parquet").read_bytes()[:300]), "its SHA-256 differs", 3),
    "a shard forged": (_forge, "its SHA-256 differs", 3),
    "a shard copied over another": (lambda r: _copy(r, "000000.parquet", "000001.parquet"),
                                    "its SHA-256 differs", 3),
    "the index names a missing shard": (lambda r: (r / "000001.parquet").unlink(),
                                        "000001.parquet: is missing", 3),
    "the index's row count disagrees": (
        lambda r: _edit_index(r, lambda d: d["shards"][0].update(rows=4)),
        "holds 3 runs, but the index says 4", 3),
    "the index's digest disagrees": (
        lambda r: _edit_index(r, lambda d: d["shards"][1].update(sha256="0" * 64)),
        "its SHA-256 differs", 3),
    "the index is cut short": (lambda r: (r / "index.json").write_text(
        (r / "index.json").read_text()[:50]), "index.json: cannot be read as JSON", 6),
    "the index of another campaign": (
        lambda r: _edit_index(r, lambda d: d.update(fingerprint="0" * 64)),
        "index.json: belongs to another campaign", 6),
}


@pytest.mark.parametrize("kind", sorted(SHARD_DAMAGE))
def test_a_shard_or_index_that_cannot_be_trusted_is_set_aside(sharded, fault_inputs,
                                                              fault_reference, tmp_path, capsys,
                                                              small_shards, kind):
    out = copy_folder(sharded, tmp_path / "out")
    damage, says, rerun = SHARD_DAMAGE[kind]
    damage(out / "shards")
    code, stdout, err = resume(capsys, fault_inputs, out)
    assert code == 0, err
    lines = err.strip().splitlines()
    assert "Traceback" not in err and any(says in line for line in lines), err
    assert all(line.startswith("missionsim: ") for line in lines)
    assert f"({rerun} runs run now)" in stdout
    assert_same_table(out, fault_reference[1])
    if "missing" not in kind:
        assert (out / "set-aside" / "shards").is_dir()
    code, stdout, err = resume(capsys, fault_inputs, out)  # and then it is whole again
    assert code == 0 and err == "" and "(0 runs run now)" in stdout


# ---- workers and executors ----------------------------------------------------------------------

@pytest.mark.parametrize("workers,executor", [(1, "process"), (2, "dask")])
def test_workers_and_dask_give_the_rows_of_the_reference(sharded, fault_inputs, fault_reference,
                                                         tmp_path, capsys, small_shards,
                                                         workers, executor):
    if executor == "dask":
        pytest.importorskip("distributed")
    out = tmp_path / "out"
    code, _, err = cli(capsys, "campaign", fault_inputs, "--out", out, "--workers", workers,
                       "--executor", executor, "--quiet")
    assert code == 0, err
    assert entries(out / "shards") == ["000000.parquet", "000001.parquet", "index.json"]
    assert_same_table(out, fault_reference[1])
    assert_same_rows(pd.read_parquet(out / "runs.parquet"),
                     pd.read_parquet(sharded / "runs.parquet"))


# ---- the table: exact, against runs_frame -------------------------------------------------------

def _record(i, status="ok", summary=None, overrides=None, case="a"):
    return seal({"index": i, "run_id": f"{case}/p0/r{i}", "case": case, "replication": i,
                 "seed": 100 + i, "status": status,
                 "error": None if status == "ok" else "RuntimeError: no", "overrides":
                 overrides if overrides is not None else {}, "summary": summary or {},
                 "steps": None}, "f" * 64)


RECORD_SETS = {
    "one kind each": [_record(i, summary={"x": 1.5 * i, "n": i, "t": "s", "b": True})
                      for i in range(5)],
    "failed runs make int columns float": [
        _record(0, summary={"n": 3, "o": "goal"}), _record(1, "failed"),
        _record(2, summary={"n": 4, "o": "goal"})],
    "a source of failed runs only": [_record(0, summary={"n": 3}), _record(1, summary={"n": 4}),
                                     _record(2, "failed"), _record(3, "failed")],
    "an observer of several kinds": [_record(0, summary={"v": 1}), _record(1, summary={"v": "s"}),
                                     _record(2, summary={"v": 2.5}),
                                     _record(3, summary={"v": None})],
    "bools among numbers": [_record(0, summary={"v": True}), _record(1, summary={"v": 2}),
                            _record(2, summary={"v": False})],
    "bools and missing": [_record(0, summary={"v": True}), _record(1, summary={})],
    "none everywhere": [_record(i, summary={"v": None}) for i in range(3)],
    "nan and inf": [_record(0, summary={"v": float("nan")}), _record(1, summary={"v": 1e300}),
                    _record(2, summary={"v": float("inf")})],
    "keys in another order later": [_record(0, summary={"a": 1, "b": 2}),
                                    _record(1, summary={"c": 3, "b": 1, "a": 0})],
    "overrides: lists, defaults, kinds": [
        _record(0, overrides={"vehicle.speeds": [0.5, 1.0], "cost.w_time": 1}, case="a"),
        _record(1, overrides={"cost.w_time": 0.5}, case="b"),
        _record(2, overrides={"vehicle.speeds": [1.0]}, case="c")],
}
BASE = {"vehicle": {"speeds": [0.25, 1.0]}, "cost": {"w_time": 0.2}}


def _keys_of(records):
    keys: dict[str, None] = {}
    for r in records:
        keys.update(dict.fromkeys(r["overrides"]))
    return list(keys)


@pytest.mark.parametrize("kind", sorted(RECORD_SETS))
def test_encode_and_decode_give_the_records_back_exactly(kind):
    records = RECORD_SETS[kind]
    back = shards.decode(shards.encode(records[::-1]))
    assert [json.dumps(r) for r in back] == [json.dumps(r) for r in records]  # key order too


@pytest.mark.parametrize("kind", sorted(RECORD_SETS))
def test_the_streamed_table_is_runs_frames(kind, tmp_path, monkeypatch):
    """Split over sources (and windows of 2 runs) with a failed row that a later source
    replaces, the streamed file reads back as runs_frame's written whole."""
    monkeypatch.setattr(assembly, "WINDOW", 2)
    records = RECORD_SETS[kind]
    keys = _keys_of(records)
    expected = runs_frame({r["index"]: r for r in records}, keys, BASE)
    expected.to_parquet(tmp_path / "whole.parquet", index=False)
    superseded = {**records[-1], "status": "failed", "error": "E", "summary": {}}
    parts = [[superseded], records[:2], records[2:]]
    sources = [assembly.table_source(shards.encode(p)) for p in parts if p]
    table = assembly.RunsTable(sources, len(records), keys, BASE)
    assert len(table.missing()) == 0
    table.to_parquet(tmp_path / "streamed.parquet")
    whole = pd.read_parquet(tmp_path / "whole.parquet")
    streamed = pd.read_parquet(tmp_path / "streamed.parquet")
    pd.testing.assert_frame_equal(streamed, whole)
    assert pq.read_schema(tmp_path / "streamed.parquet").equals(
        pq.read_schema(tmp_path / "whole.parquet"))


def test_a_report_of_an_unfinished_sharded_campaign_reads_the_shards(sharded, fault_reference,
                                                                     tmp_path):
    from missionsim.campaign.store import read_manifest, read_runs

    out = copy_folder(sharded, tmp_path / "out")
    (out / "runs.parquet").unlink()
    gone = entries(out / "runs")[0]
    (out / "runs" / gone).unlink()
    runs = read_runs(out, read_manifest(out))
    left = [i for i in range(N_RUNS) if i != int(gone[:6])]
    assert list(runs.run) == left
    reference = fault_reference[1]
    assert_same_rows(runs, reference[reference.run.isin(left)], check_dtype=False)


def test_a_dry_run_says_what_the_folder_holds_from_its_index(sharded, fault_inputs, tmp_path,
                                                             capsys):
    out = copy_folder(sharded, tmp_path / "out")
    (out / "runs" / entries(out / "runs")[0]).unlink()
    code, stdout, _ = cli(capsys, "campaign", fault_inputs, "--out", out, "--dry-run")
    assert code == 0
    assert ("on disk: 2 shards of 6 runs (6 ok) and 1 records in runs/: about 7 of 8 runs "
            "done, 1 to run") in stdout


def test_records_that_waited_too_long_go_a_file_each_and_are_packed(fault_inputs,
                                                                     fault_reference, tmp_path,
                                                                     monkeypatch, small_shards):
    """FLUSH_SECONDS = 0: every record has waited too long when it arrives, and one record is
    fewer than MIN_SHARD: it is written as a file; three files are packed into a shard."""
    from missionsim.campaign import load_campaign, store
    from missionsim.campaign.worker import RunRecord

    monkeypatch.setattr(store, "FLUSH_SECONDS", 0.0)
    campaign = load_campaign(fault_inputs)
    out = tmp_path / "out"
    seen = []
    with store.RunStore.open(out, campaign) as st:
        for i in range(N_RUNS):
            data = json.loads((fault_reference[0] / "runs" / f"{i:06d}.json").read_text())
            fields = {k: data[k] for k in ("index", "run_id", "case", "replication", "seed",
                                           "status", "error", "overrides", "summary")}
            st.write(RunRecord(**fields))
            st.settle()  # the record files in the store's threads are on disk
            seen.append((len(entries(out / "runs")), len(st.shards.entries)))
        runs = st.assemble()
    assert seen == [(1, 0), (2, 0), (0, 1), (1, 1), (2, 1), (0, 2), (1, 2), (2, 2)]
    assert_same_rows(runs, fault_reference[1])
