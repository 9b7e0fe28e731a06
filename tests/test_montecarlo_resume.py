"""Resume: a run killed at any moment and restarted with --resume ends with the same tables."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pandas as pd
import pytest

from hpfcan.study.chunkstore import ChunkStore
from hpfcan.study.montecarlo import run_montecarlo
from tests.held_chunks import held_command, held_files
from tests.montecarlo_scenarios import tiny_config, write_tiny_config

REPO = Path(__file__).resolve().parents[1]
#: The killed run: enough chunks that the kill lands mid-run, small enough to stay quick.
KILL_TRAJECTORIES = 800
KILL_CHUNK = 20
#: Chunks written before the kill (one worker: the next one holds, tests/held_chunks.py).
KILLED_AFTER = 2
#: Give up waiting for the subprocess to write its first chunks after this long [s]:
#: generous, a cold numba cache on a heavily loaded machine took 190 s to the first chunk.
START_TIMEOUT_S = 300.0


def _tables(out_dir):
    return (
        pd.read_parquet(out_dir / "trajectories.parquet"),
        pd.read_parquet(out_dir / "samples.parquet"),
    )


def _assert_same_tables(a, b):
    for left, right in zip(_tables(a), _tables(b), strict=True):
        pd.testing.assert_frame_equal(left, right, check_exact=True)


def test_resume_after_sigkill_gives_the_uninterrupted_tables(tmp_path):
    config = write_tiny_config(
        tmp_path / "tiny.yaml", trajectories=KILL_TRAJECTORIES, chunk_size=KILL_CHUNK, workers=1
    )
    killed = tmp_path / "killed"
    held = tmp_path / "held"
    held.mkdir()
    # chunks from KILLED_AFTER on hold (tests/held_chunks.py): the kill lands mid-run
    proc = subprocess.Popen(
        held_command(held, KILLED_AFTER, True, "montecarlo", str(config), "--out", str(killed)),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        cwd=REPO,
    )
    store = ChunkStore(killed)
    deadline = time.monotonic() + START_TIMEOUT_S
    while not held_files(held):
        if proc.poll() is not None:
            pytest.fail(f"the run ended before it was killed: {proc.stderr.read().decode()}")
        if time.monotonic() > deadline:
            proc.kill()
            proc.wait()
            pytest.fail("the run held no chunk in time")
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    assert not store.is_complete() and store.has_plan()
    done_at_kill = store.chunk_state(store.load_plan()).done
    chunks = KILL_TRAJECTORIES // KILL_CHUNK
    assert done_at_kill == set(range(KILLED_AFTER))

    cfg = tiny_config(trajectories=KILL_TRAJECTORIES, chunk_size=KILL_CHUNK, workers=2)
    resumed = run_montecarlo(cfg, killed, resume=True, progress=False)
    assert resumed.reused_chunks >= len(done_at_kill)
    assert resumed.computed_chunks + resumed.reused_chunks == chunks
    assert resumed.manifest["reused_trajectories"] == resumed.reused_chunks * KILL_CHUNK
    assert [s["resumed"] for s in resumed.manifest["plan"]["sessions"]] == [False, True]

    reference = tmp_path / "reference"
    run_montecarlo(
        tiny_config(trajectories=KILL_TRAJECTORIES, chunk_size=KILL_CHUNK),
        reference,
        progress=False,
    )
    _assert_same_tables(killed, reference)
    assert sorted(p.name for p in killed.iterdir()) == sorted(p.name for p in reference.iterdir())
    assert [p.name for p in killed.rglob(".*")] == [".hpfcan"]  # the marker, no temporaries


class _KilledError(Exception):
    """Stands for the process dying at a chosen point of a chunk write."""


def test_kill_between_the_two_renames_of_a_chunk(tmp_path, monkeypatch):
    """Samples part renamed, trajectories part not yet (plus a stray temp file): resume fixes it."""
    cfg = tiny_config(trajectories=40, chunk_size=8)
    out = tmp_path / "mc"
    original = ChunkStore.write_chunk
    calls = []

    def dying_write(self, plan, chunk, trajectories, samples, meta):
        calls.append(chunk)
        if len(calls) == 3:
            (self.samples_dir / f".part-{chunk:05d}.parquet.x.tmp").write_bytes(b"half a file")
            samples.iloc[:0].to_parquet(self.samples_dir / f"part-{chunk:05d}.parquet")
            raise _KilledError
        original(self, plan, chunk, trajectories, samples, meta)

    monkeypatch.setattr(ChunkStore, "write_chunk", dying_write)
    with pytest.raises(_KilledError):
        run_montecarlo(cfg, out, progress=False)
    monkeypatch.setattr(ChunkStore, "write_chunk", original)
    store = ChunkStore(out)
    state = store.chunk_state(store.load_plan())
    assert state.done == set(calls[:2])
    assert state.damaged == (f"samples.parquet/part-{calls[2]:05d}.parquet",)

    # the resumed session asks for another chunk size: the stored plan's layout is kept
    resumed = run_montecarlo(
        tiny_config(trajectories=40, chunk_size=5, workers=2), out, resume=True, progress=False
    )
    assert resumed.computed_chunks == 3 and resumed.manifest["plan"]["chunk_size"] == 8
    reference = tmp_path / "reference"
    run_montecarlo(cfg, reference, progress=False)
    _assert_same_tables(out, reference)
    assert [p.name for p in out.rglob(".*")] == [".hpfcan"]
