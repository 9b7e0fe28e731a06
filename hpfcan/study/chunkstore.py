"""A Monte-Carlo output directory filled chunk by chunk, safe to kill and resume at any moment.

Layout of ``DIR`` while a run is in progress (or after it was killed)::

    DIR/config.yaml                            the resolved scenario (written first)
    DIR/chunks/plan.json                       what is being computed (see below)
    DIR/chunks/trajectories-00012.parquet      chunk 12's rows of trajectories.parquet
    DIR/samples.parquet/part-00012.parquet     chunk 12's rows of samples.parquet

and once it is complete::

    DIR/config.yaml  DIR/manifest.json  DIR/trajectories.parquet  DIR/samples.parquet/part-*.parquet

Every file is written under a hidden temporary name in its final folder and renamed into
place (``os.replace``, atomic on POSIX), so a file that exists under its final name is
complete, whatever moment the process was killed at (even SIGKILL: the data already handed to
the kernel survives the process). A chunk counts as done when its ``trajectories-*`` file
exists; the samples part is renamed into place before it, so a done chunk always has both.
Readers of the samples directory (pyarrow datasets, hence ``pandas.read_parquet``) skip
hidden files, and read the zero-padded parts in name order, i.e. in chunk order.

``plan.json`` holds the study fingerprint (a hash of the resolved scenario without the
execution-only settings), the number of trajectories, the chunk layout and the provenance of
the first session. Resuming checks the fingerprint, so chunks of two different studies never
mix; the chunk layout of the plan is kept, whatever the current settings.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pandas as pd

from hpfcan.errors import ResultsError
from hpfcan.output.staging import write_json_atomic
from hpfcan.output.tables import write_config, write_table
from hpfcan.scenario.config import ScenarioConfig

__all__ = ["ChunkStore", "study_differences"]

_PLAN = "plan.json"
_LOCK = ".montecarlo.lock"
_CHUNK_NAME = re.compile(r"^trajectories-(\d+)\.parquet$")


def study_differences(old: Any, new: Any, prefix: str = "") -> list[str]:
    """Dotted paths (with both values) where two resolved config dicts differ."""
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for key in sorted(set(old) | set(new)):
            out += study_differences(old.get(key), new.get(key), f"{prefix}{key}.")
        return out
    return [] if old == new else [f"{prefix.rstrip('.')}: {old!r} in the directory, {new!r} now"]


def _tmp_path(final: Path) -> Path:
    fd, name = tempfile.mkstemp(dir=final.parent, prefix=f".{final.name}.", suffix=".tmp")
    os.close(fd)
    return Path(name)


def write_table_atomic(frame: pd.DataFrame, path: Path, meta: dict[str, Any]) -> None:
    """:func:`hpfcan.output.tables.write_table` into a hidden temporary file, then rename it."""
    tmp = _tmp_path(path)
    try:
        write_table(frame, tmp, meta)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


class ChunkStore:
    """The files of one Monte-Carlo output directory (see the module docstring)."""

    def __init__(self, out_dir: str | Path):
        self.root = Path(out_dir)
        self.chunks_dir = self.root / "chunks"
        self.samples_dir = self.root / "samples.parquet"
        self.trajectories_path = self.root / "trajectories.parquet"
        self.manifest_path = self.root / "manifest.json"

    # -- state -------------------------------------------------------------------------------
    def is_complete(self) -> bool:
        """True once the manifest (written last) exists."""
        return self.manifest_path.is_file()

    def has_plan(self) -> bool:
        """True when an unfinished run is stored here."""
        return (self.chunks_dir / _PLAN).is_file()

    def is_empty(self) -> bool:
        """True when the directory does not exist or holds nothing but hidden files."""
        if not self.root.exists():
            return True
        return self.root.is_dir() and all(p.name.startswith(".") for p in self.root.iterdir())

    @contextmanager
    def locked(self) -> Iterator[None]:
        """Hold an exclusive lock on the directory for the duration of the block.

        A second run on the same directory (e.g. a --resume while the first is still going)
        is refused. The lock is the kernel's (``flock``), so it dies with its process, even
        on SIGKILL; the lock file is removed once the run is complete.
        """
        import fcntl

        self.root.mkdir(parents=True, exist_ok=True)
        path = self.root / _LOCK
        with open(path, "a+", encoding="utf-8") as handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                handle.seek(0)
                holder = handle.read().strip() or "unknown"
                raise ResultsError(
                    f"{self.root}: another hpfcan montecarlo (pid {holder}) is writing into it; "
                    "wait for it to finish or choose another --out"
                ) from None
            handle.truncate(0)
            handle.write(f"{os.getpid()}\n")
            handle.flush()
            try:
                yield
            finally:
                if self.is_complete():
                    path.unlink(missing_ok=True)

    def check_usable(self, resume: bool) -> None:
        """Refuse a directory that this run must not write into."""
        if self.root.exists() and not self.root.is_dir():
            raise ResultsError(f"{self.root}: exists and is not a directory; choose another --out")
        if self.is_empty():
            return
        if not resume:
            raise ResultsError(
                f"{self.root}: is not empty; pass --resume to continue the Monte-Carlo run "
                "stored there, or choose another --out"
            )
        if not (self.has_plan() or self.is_complete()):
            raise ResultsError(
                f"{self.root}: holds no hpfcan Monte-Carlo run (no chunks/plan.json or "
                "manifest.json), so there is nothing to resume; choose another --out"
            )

    def load_plan(self) -> dict[str, Any]:
        """The stored plan (of an unfinished run) or the manifest's copy (of a finished one)."""
        path = self.chunks_dir / _PLAN if self.has_plan() else self.manifest_path
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as err:
            raise ResultsError(f"{path}: cannot be read ({err}); choose another --out") from None
        return data if path.name == _PLAN else data["plan"]

    def check_same_study(self, plan: dict[str, Any]) -> dict[str, Any]:
        """Return the stored plan; raise if it belongs to a different study than `plan`."""
        stored = self.load_plan()
        if stored["study_sha256"] != plan["study_sha256"]:
            diff = study_differences(stored["study"], plan["study"])
            listed = "\n  ".join(diff[:8] or ["(hpfcan version or fingerprint rules changed)"])
            raise ResultsError(
                f"{self.root}: holds a different Monte-Carlo study, so it cannot be resumed "
                f"with these settings:\n  {listed}\nresume with the same CONFIG and options, "
                "or choose another --out"
            )
        return stored

    # -- writing -----------------------------------------------------------------------------
    def create(self, plan: dict[str, Any], cfg: ScenarioConfig) -> None:
        """Start an empty run: folders, the plan and config.yaml."""
        self.chunks_dir.mkdir(parents=True, exist_ok=True)
        self.samples_dir.mkdir(exist_ok=True)
        tmp = _tmp_path(self.root / "config.yaml")
        write_config(cfg, tmp)
        os.replace(tmp, self.root / "config.yaml")
        write_json_atomic(plan, self.chunks_dir / _PLAN)

    def add_session(self, session: dict[str, Any]) -> dict[str, Any]:
        """Append a session record (backend, workers, start time) to the plan; return the plan."""
        plan = self.load_plan()
        plan.setdefault("sessions", []).append(
            {**session, "started_utc": datetime.now(UTC).isoformat(timespec="seconds")}
        )
        write_json_atomic(plan, self.chunks_dir / _PLAN)
        return plan

    def _name(self, plan: dict[str, Any], chunk: int) -> str:
        return f"{chunk:0{plan['name_digits']}d}"

    def done_chunks(self) -> set[int]:
        """Indices of the chunks whose files are complete."""
        if not self.chunks_dir.is_dir():
            return set()
        return {
            int(match.group(1))
            for path in self.chunks_dir.iterdir()
            if (match := _CHUNK_NAME.match(path.name))
        }

    def write_chunk(
        self,
        plan: dict[str, Any],
        chunk: int,
        trajectories: pd.DataFrame,
        samples: pd.DataFrame,
        meta: dict[str, Any],
    ) -> None:
        """Samples part first, then the trajectories part that marks the chunk as done."""
        name = self._name(plan, chunk)
        write_table_atomic(samples, self.samples_dir / f"part-{name}.parquet", meta)
        write_table_atomic(trajectories, self.chunks_dir / f"trajectories-{name}.parquet", meta)

    def read_trajectories(self, plan: dict[str, Any]) -> pd.DataFrame:
        """All chunk rows in chunk order (every chunk must be done)."""
        frames = [
            pd.read_parquet(self.chunks_dir / f"trajectories-{self._name(plan, k)}.parquet")
            for k in range(plan["chunks"])
        ]
        return pd.concat(frames, ignore_index=True)

    def finish(
        self, trajectories: pd.DataFrame, meta: dict[str, Any], manifest: dict[str, Any]
    ) -> None:
        """Write trajectories.parquet, then manifest.json (the completion marker); tidy up."""
        write_table_atomic(trajectories, self.trajectories_path, meta)
        write_json_atomic(manifest, self.manifest_path)
        self.tidy()

    def tidy(self) -> None:
        """Remove the chunk folder and hidden temporaries left by killed writers."""
        shutil.rmtree(self.chunks_dir, ignore_errors=True)
        for folder in (self.root, self.samples_dir):
            for path in folder.glob(".*.tmp"):  # never the lock, which ends in .lock
                path.unlink(missing_ok=True)

    def read_manifest(self) -> dict[str, Any]:
        """The manifest of a complete run."""
        return json.loads(self.manifest_path.read_text(encoding="utf-8"))
