"""The Dask backend on a real local cluster (scheduler and two worker processes on loopback)."""

from __future__ import annotations

import json
import os

import pandas as pd
import pytest
from typer.testing import CliRunner

from hpfcan.cli import app
from hpfcan.errors import BackendError
from hpfcan.study import backend
from hpfcan.study.montecarlo import run_montecarlo
from tests.montecarlo_scenarios import tiny_config, write_tiny_config

distributed = pytest.importorskip("distributed")

#: Seconds to wait for an unreachable scheduler in the error test (the default is 10 s).
UNREACHABLE_TIMEOUT_S = 1.0


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    ) as local:
        yield local


def test_dask_cluster_gives_the_loky_tables(tmp_path, cluster):
    config = write_tiny_config(tmp_path / "tiny.yaml", trajectories=30, chunk_size=4)
    result = CliRunner().invoke(
        app,
        [
            "montecarlo",
            str(config),
            "--out",
            str(tmp_path / "dask"),
            "--backend",
            "dask",
            "--scheduler",
            cluster.scheduler_address,
        ],
    )
    assert result.exit_code == 0, result.output
    assert "on dask, 2 worker(s)" in result.output
    loky = run_montecarlo(
        tiny_config(trajectories=30, chunk_size=4, workers=2), tmp_path / "loky", progress=False
    )
    assert loky.manifest["backend"] == "loky"
    for name in ("trajectories.parquet", "samples.parquet"):
        pd.testing.assert_frame_equal(
            pd.read_parquet(tmp_path / "dask" / name),
            pd.read_parquet(tmp_path / "loky" / name),
            check_exact=True,
        )
    with distributed.Client(cluster.scheduler_address) as client:
        cluster_pids = set(client.run(os.getpid).values())
    manifest = json.loads((tmp_path / "dask" / "manifest.json").read_text())
    assert {int(pid) for pid in manifest["peak_rss_mb"]["workers"]} <= cluster_pids


def test_unreachable_scheduler_is_one_clear_error(tmp_path, monkeypatch):
    monkeypatch.setattr(backend, "CONNECT_TIMEOUT_S", UNREACHABLE_TIMEOUT_S)
    cfg = tiny_config(trajectories=4, backend="dask", scheduler="tcp://127.0.0.1:9")
    with pytest.raises(BackendError, match=r"--scheduler tcp://127.0.0.1:9: cannot reach"):
        run_montecarlo(cfg, tmp_path / "out", progress=False)


def test_a_server_that_is_no_scheduler_is_one_line_and_no_late_traceback(tmp_path):
    """A port that answers with something else (here an HTTP error) is one error line; the
    half-built client is closed, so no TimeoutError traceback follows 20 s later."""
    import socket
    import subprocess
    import sys
    import threading

    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]

    def answer_everything():
        with server:
            while True:
                try:
                    conn, _ = server.accept()
                except OSError:
                    return
                conn.recv(1024)
                conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n" * 4)

    threading.Thread(target=answer_everything, daemon=True).start()
    config = write_tiny_config(tmp_path / "tiny.yaml", trajectories=4, chunk_size=4)
    command = [sys.executable, "-m", "hpfcan", "montecarlo", str(config)]
    command += ["--out", str(tmp_path / "out"), "--scheduler", f"tcp://127.0.0.1:{port}"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    server.close()
    assert done.returncode == 1
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: --scheduler tcp://127.0.0.1:{port}")
    assert "Traceback" not in done.stderr + done.stdout
    assert not (tmp_path / "out").exists()
