"""Fault injection, part 1: kills, concurrent writers, tampered records and changed inputs.

Every probe ends with the exit code, the one line it prints, and (where the campaign can go on)
a final table identical to an uninterrupted run.  docs/reliability.md maps the promises to
these tests.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest
from fault_kit import (
    N_RUNS,
    assert_same_table,
    cli,
    copy_folder,
    env,
    one_line,
    run_cli,
    write_inputs,
)

from missionsim import plugins
from missionsim.campaign import execute_campaign
from missionsim.campaign.store import RunStore


@pytest.fixture(scope="module")
def reference_steps(fault_inputs, fault_reference, tmp_path_factory):
    """The same campaign with --steps: its folder and its steps dataset.  A folder of its own
    each time: xdist can split this module's tests between other modules' on one worker, and
    pytest then sets the module's fixtures up again."""
    out = tmp_path_factory.mktemp("reference-steps") / "out"
    done = execute_campaign(fault_inputs, workers=2, out=out, steps=True, progress="quiet")
    assert_same_table(done.out, fault_reference[1])
    return done.out, pd.read_parquet(done.out / "steps")


def _records(out):
    return sorted(p.name for p in (out / "runs").iterdir())


def _resume(capsys, fault_inputs, out):
    return cli(capsys, "campaign", fault_inputs, "--out", out, "--resume", "--quiet")


@pytest.fixture
def fault_plugins(monkeypatch):
    """This process loads the fault-injection plugins too, as the campaigns started in a
    subprocess with them do (the fingerprint names every plugin loaded)."""
    monkeypatch.setenv("MISSIONSIM_PLUGINS", "missionsim_fault_plugins")
    plugins.reset()
    yield
    plugins.reset()


def _start_slow(path, out, workers, seconds):
    """The campaign in a subprocess, every mission slowed down by ``seconds``."""
    return subprocess.Popen([sys.executable, "-m", "missionsim", "campaign", str(path), "--out",
                             str(out), "--workers", str(workers), "--quiet"],
                            env=env(MISSIONSIM_PLUGINS="missionsim_fault_plugins",
                                    MISSIONSIM_TEST_SLOW=str(seconds)),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_records(out, at_least, proc, timeout=60.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        runs = out / "runs"
        if runs.is_dir() and sum(p.suffix == ".json" for p in runs.iterdir()) >= at_least:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.01)
    raise AssertionError("the campaign wrote no records in time")


# ---- SIGKILL at several points, and of one worker -------------------------------------------

@pytest.mark.parametrize("point,steps", [
    ("first-record", False),   # the manifest is written, no record yet
    ("before-record", True),   # the 3rd run's steps file is written, its record is not
    ("mid-record", False),     # the 3rd record's temp file is written, its rename is not
    ("assembly", False),       # every record is written, runs.parquet is not
    ("summary", False),        # runs.parquet is written, summary.csv is not
])
def test_sigkill_at_each_point_then_resume(fault_inputs, fault_reference, reference_steps, tmp_path,
                                           capsys, point, steps):
    out = tmp_path / "out"
    flags = ["--steps"] if steps else []
    proc = run_cli("campaign", str(fault_inputs), "--out", str(out), "--workers", "2", "--quiet",
                   *flags, driver=[point, "3"])
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    assert not (out / "summary.csv").exists()
    code, stdout, err = _resume(capsys, fault_inputs, out)
    assert code == 0, err
    assert err == ""  # the temp file and the uncommitted steps file go without a word
    assert "runs.parquet" in stdout.replace("\n", "")  # a long folder path wraps
    assert _records(out) == [f"{i:06d}.json" for i in range(N_RUNS)]
    assert not (out / ".missionsim.lock").exists() and not (out / "set-aside").exists()
    assert_same_table(out, fault_reference[1])
    if steps:
        pd.testing.assert_frame_equal(pd.read_parquet(out / "steps"), reference_steps[1])


def test_sigkill_of_one_worker_fails_its_run_and_resume_reruns_it(fault_plugins, fault_inputs, fault_reference,
                                                                  tmp_path, capsys):
    out = tmp_path / "out"
    proc = run_cli("campaign", str(fault_inputs), "--out", str(out), "--workers", "2", "--quiet",
                   MISSIONSIM_PLUGINS="missionsim_fault_plugins",
                   MISSIONSIM_TEST_KILL_ONCE=str(tmp_path / "killed"))
    assert proc.returncode == 1, proc.stderr
    assert one_line(proc.stderr) == (f"missionsim: 1 of {N_RUNS} runs failed (status and error "
                                     f"in {out}/runs.parquet)")
    failed = pd.read_parquet(out / "runs.parquet").query("status == 'failed'")
    assert len(failed) == 1 and "killed by signal SIGKILL" in failed.error.iloc[0]
    code, _, err = _resume(capsys, fault_inputs, out)
    assert code == 0 and err == ""
    assert_same_table(out, fault_reference[1])


def test_sigkill_frees_the_folder_while_its_workers_still_run(fault_plugins, fault_inputs, fault_reference,
                                                              tmp_path, capsys):
    """The workers close their copy of the lock: a resume need not wait for them."""
    out = tmp_path / "out"
    proc = _start_slow(fault_inputs, out, workers=2, seconds=0.4)
    _wait_for_records(out, 1, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait(10)
    code, _, err = _resume(capsys, fault_inputs, out)  # at once: its workers sleep in a mission
    assert code == 0, err
    assert_same_table(out, fault_reference[1])


def test_a_run_sent_to_a_worker_that_just_died_is_kept_for_the_supervisor(fault_inputs):
    """The pipe to a dead worker is broken; the send is not an error: the runs stay with the
    worker's slot, which fails the first and requeues the rest once its death is seen."""
    from missionsim.campaign import load_campaign
    from missionsim.campaign.executors import _Slot
    from missionsim.campaign.worker import Job

    campaign = load_campaign(fault_inputs)
    slot = _Slot(Job.here(campaign.base))
    try:
        slot.proc.kill()
        slot.proc.join(10)
        slot.give(list(campaign.runs[:2]))
        assert slot.unfinished() == list(campaign.runs[:2])
    finally:
        slot.stop()


# ---- concurrent writers -----------------------------------------------------------------------

def test_a_second_writer_gets_exit_2_naming_the_holder(fault_plugins, fault_inputs, fault_reference, tmp_path,
                                                       capsys):
    out = tmp_path / "out"
    first = _start_slow(fault_inputs, out, workers=1, seconds=0.3)
    _wait_for_records(out, 1, first)
    for extra in (["--force"], ["--resume"]):
        code, _, err = cli(capsys, "campaign", fault_inputs, "--out", out, "--quiet", *extra)
        assert code == 2
        line = one_line(err)
        assert "in use by another missionsim process" in line and f"pid {first.pid}" in line
    code, _, err = cli(capsys, "run", fault_inputs.parent / "scenario.toml", "--out", out)
    assert code == 2 and "is a campaign folder" in one_line(err)
    stdout, stderr = first.communicate(timeout=120)
    assert first.returncode == 0, stderr
    assert f"campaign faulty: {N_RUNS} runs" in stdout
    assert_same_table(out, fault_reference[1])


def test_a_campaign_never_reports_success_with_runs_missing(fault_inputs, fault_reference, tmp_path,
                                                            capsys, monkeypatch):
    out = tmp_path / "out"
    write = RunStore.write

    def lose_run_5(self, record):  # as if someone removed its record during the campaign
        if record.index != 5:
            write(self, record)
    monkeypatch.setattr(RunStore, "write", lose_run_5)
    code, _, err = cli(capsys, "campaign", fault_inputs, "--out", out, "--quiet")
    assert code == 2
    assert one_line(err) == (f"missionsim: error: {out}: 1 of {N_RUNS} runs have no record "
                             "(run 5 first); continue with --resume")
    assert not (out / "runs.parquet").exists()
    monkeypatch.setattr(RunStore, "write", write)
    code, _, err = _resume(capsys, fault_inputs, out)
    assert code == 0 and err == ""
    assert_same_table(out, fault_reference[1])


# ---- tampered records -------------------------------------------------------------------------

def _edit(path, change):
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))


def _other_campaign(data):
    from missionsim.campaign.records import seal

    data.pop("digest")
    data.update(seal(data, "0" * 64))


TAMPER = {  # what is done to runs/ -> what the one line says, and the run that runs again
    "copied over another": (lambda r: (r / "000002.json").write_text(
        (r / "000001.json").read_text()), "claims to be run 1, but its file is run 2's", 2),
    "stray record": (lambda r: (r / "000008.json").write_text((r / "000001.json").read_text()),
                     "no run 8 in this campaign (it has 8 runs)", None),
    "stray name": (lambda r: (r / "000001 (copy).json").write_text("{}"),
                   "not named like a run record", None),
    "an empty list": (lambda r: (r / "000003.json").write_text("[]"),
                      "holds a JSON list, not a run record", 3),
    "null": (lambda r: (r / "000003.json").write_text("null"), "holds null, not a run record",
             3),
    "no case": (lambda r: _edit(r / "000004.json", lambda d: d.pop("case")), "has no 'case'", 4),
    "a non-numeric metric": (lambda r: _edit(r / "000004.json", lambda d: d["summary"].update(
        path_length="long")), "its summary's 'path_length' is 'long', not a number", 4),
    "an edited value": (lambda r: _edit(r / "000006.json", lambda d: d["summary"].update(
        path_length=d["summary"]["path_length"] + 1)), "was changed after it was written", 6),
    "half a file": (lambda r: (r / "000007.json").write_text((r / "000007.json").read_text()[:40]),
                    "is not JSON", 7),
    "another campaign's record": (lambda r: _edit(r / "000001.json", _other_campaign),
                                  "belongs to another campaign", 1),
    "a folder in its place": (lambda r: ((r / "000005.json").unlink(),
                                         (r / "000005.json").mkdir(),
                                         (r / "000005.json" / "x").write_text("x")),
                              "is a folder, not a run record", 5),
}


@pytest.mark.parametrize("kind", sorted(TAMPER))
def test_a_tampered_record_is_set_aside_and_its_run_runs_again(fault_reference, fault_inputs,
                                                                tmp_path, capsys, kind):
    out = copy_folder(fault_reference[0], tmp_path / "out")
    tamper, says, rerun = TAMPER[kind]
    tamper(out / "runs")
    code, stdout, err = _resume(capsys, fault_inputs, out)
    assert code == 0, err
    line = one_line(err)
    assert says in line and f"set aside in {out}/set-aside/runs/" in line
    if rerun is None:
        assert line.endswith(", not counted")
        assert "resuming" not in stdout and "(0 runs run now)" in stdout
    else:
        assert line.endswith(f"; run {rerun} runs again") and "(1 runs run now)" in stdout
    assert _records(out) == [f"{i:06d}.json" for i in range(N_RUNS)]
    assert_same_table(out, fault_reference[1])


@pytest.mark.parametrize("damage,says", [
    (lambda p, other: p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2]),
     "has a steps file that cannot be read"),
    (lambda p, other: p.write_bytes(other.read_bytes()), "has a steps file of"),
    (lambda p, other: p.unlink(), "has no steps file"),
    (lambda p, other: pd.read_parquet(p).assign(fault_true=12345.0).to_parquet(p, index=False),
     "has a steps file that is not the one it was written with"),  # forged: all else checks out
])
def test_a_damaged_steps_file_reruns_its_run(fault_reference, reference_steps, fault_inputs,
                                             tmp_path, capsys, damage, says):
    out = copy_folder(reference_steps[0], tmp_path / "out")
    damage(out / "steps" / "000003.parquet", out / "steps" / "000001.parquet")
    code, _, err = _resume(capsys, fault_inputs, out)
    assert code == 0, err
    line = one_line(err)
    assert line.startswith(f"missionsim: {out}/runs/000003.json: ") and says in line
    assert_same_table(out, fault_reference[1])
    pd.testing.assert_frame_equal(pd.read_parquet(out / "steps"), reference_steps[1])


# ---- changed input files -----------------------------------------------------------------------

@pytest.fixture
def from_file(monkeypatch):
    """The ``from_file`` estimator (a plugin that reads a file) here and in every worker."""
    monkeypatch.setenv("MISSIONSIM_PLUGINS", "missionsim_fault_plugins")
    plugins.reset()
    yield
    plugins.reset()


@pytest.mark.parametrize("changed", ["map.csv", "scenario.toml", "guess.txt"])
def test_resume_refuses_a_changed_input_file(tmp_path, capsys, from_file, changed):
    from fault_kit import SCENARIO

    scenario = SCENARIO + '[estimator]\nmethod = "from_file"\nguess_file = "GUESS"\n'
    folder = tmp_path / "inputs"
    path = write_inputs(folder, scenario=scenario.replace("GUESS", str(folder / "guess.txt")))
    (folder / "guess.txt").write_text("0.55\n")
    out = tmp_path / "out"
    assert execute_campaign(path, workers=1, out=out, progress="quiet").failed == 0
    before = _records(out)
    target = folder / changed
    edit = {"map.csv": lambda text: text.replace("0.1", "0.3", 1),
            "scenario.toml": lambda text: text + "# a comment only\n",
            "guess.txt": lambda text: "0.6\n"}[changed]
    target.write_text(edit(target.read_text()))
    code, _, err = _resume(capsys, path, out)
    assert code == 2
    assert one_line(err) == (f"missionsim: error: {out}: --resume: the folder holds another "
                             f"campaign: the input file {target} changed since it was started; "
                             "start over with --force or choose another --out")
    assert _records(out) == before and not (out / "set-aside").exists()
