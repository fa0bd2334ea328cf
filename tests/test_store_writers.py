"""The record files of a campaign written by the store's threads (missionsim.campaign.store,
``RECORD_WRITERS``): every record reaches its file, the same bytes as one after the other, and
an error of a write in a thread is raised by the store, naming the file.

The oracle is the fault-injection tests' reference campaign (one record per file, written as a
campaign writes them)."""

from __future__ import annotations

import json

import pytest
from campaign_kit import assert_same_rows
from fault_kit import N_RUNS

from missionsim.campaign import load_campaign, store
from missionsim.campaign.worker import RunRecord

FIELDS = ("index", "run_id", "case", "replication", "seed", "status", "error", "overrides",
          "summary")


def _records(reference):
    for i in range(N_RUNS):
        data = json.loads((reference / "runs" / f"{i:06d}.json").read_text())
        yield RunRecord(**{k: data[k] for k in FIELDS})


@pytest.mark.parametrize("writers", [1, 4])
def test_threads_write_every_record_as_the_reference_has_it(fault_inputs, fault_reference,
                                                            tmp_path, monkeypatch, writers):
    monkeypatch.setattr(store, "RECORD_WRITERS", writers)
    out = tmp_path / "out"
    with store.RunStore.open(out, load_campaign(fault_inputs)) as st:
        for record in _records(fault_reference[0]):
            st.write(record)
        runs = st.assemble()
    for i in range(N_RUNS):  # the sealed record, byte for byte
        name = f"runs/{i:06d}.json"
        assert (out / name).read_bytes() == (fault_reference[0] / name).read_bytes()
    assert not [p for p in (out / "runs").iterdir() if p.suffix == ".tmp"]
    assert_same_rows(runs, fault_reference[1])


def test_an_error_in_a_writing_thread_is_raised_by_the_store(fault_inputs, fault_reference,
                                                             tmp_path, monkeypatch):
    real = store.atomic_write_text

    def failing(path, text):
        if path.name == "000002.json":
            raise OSError(28, "No space left on device", str(path))
        return real(path, text)

    monkeypatch.setattr(store, "atomic_write_text", failing)
    out = tmp_path / "out"
    st = store.RunStore.open(out, load_campaign(fault_inputs))
    with pytest.raises(OSError) as err:
        try:
            for record in _records(fault_reference[0]):
                st.write(record)
            st.settle()
        finally:
            st.close(quiet=True)
    assert err.value.filename == str(out / "runs" / "000002.json")
    assert not (out / "runs" / "000002.json").exists()
    assert (out / "runs" / "000001.json").exists()
    assert not (out / ".missionsim.lock").exists()  # the lock is let go after the writes
