"""A Monte-Carlo output directory filled chunk by chunk, safe to kill and resume at any moment.

Layout of ``DIR`` (the ``chunks/`` folder stays once the run is complete, so that a damaged
part can be recomputed later)::

    DIR/.hpfcan                                the marker (kind montecarlo) and, once complete,
                                               the seal of every file (hpfcan.output.marker)
    DIR/config.yaml                            the resolved scenario (written first)
    DIR/chunks/plan.json                       what is being computed, with every chunk's SHA-256
    DIR/chunks/trajectories-00012.parquet      chunk 12's rows of trajectories.parquet
    DIR/samples.parquet/part-00012.parquet     chunk 12's rows of samples.parquet
    DIR/trajectories.parquet, DIR/manifest.json   once complete (the manifest last)

Writing a chunk: both files are written under hidden temporary names, their SHA-256 and sizes
are recorded in ``plan.json`` (replaced atomically), then the samples part and the trajectories
part are renamed into place (``os.replace``, atomic on POSIX). A chunk counts as done when both
files exist and match the digests of the plan, whatever moment the process was killed at.
Readers of the samples directory (pyarrow datasets, hence ``pandas.read_parquet``) skip hidden
files, and read the zero-padded parts in name order, i.e. in chunk order.

Resuming verifies every file (:meth:`ChunkStore.chunk_state`): a missing, truncated or corrupt
chunk is computed again; a file that belongs to another study (its ``hpfcan`` metadata names
another study hash) or that no chunk of the plan has (a stray part) is refused by name, never
deleted. ``plan.json`` holds the study fingerprint (:func:`hpfcan.study.tasks.study_fingerprint`,
input file contents included), the number of trajectories, the chunk layout sealed by
``layout_sha256`` (a hand-edited layout is refused), the provenance of the first session and
the digests. The chunk layout of the plan is kept, whatever the current settings.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pandas as pd

from hpfcan._version import __version__, source_sha256
from hpfcan.errors import ResultsError
from hpfcan.output.atomic import write_json_atomic
from hpfcan.output.marker import (
    LOCK,
    MARKER,
    directory_lock,
    file_digest,
    read_marker,
    seal,
    verify_seal,
    write_marker,
)
from hpfcan.output.tables import read_table_metadata, write_config, write_table
from hpfcan.scenario.config import ScenarioConfig

__all__ = ["ChunkStore", "ChunkState", "study_differences", "seal_plan", "LAYOUT_KEYS"]

_PLAN = "plan.json"
_KIND = "montecarlo"
#: The fields of a plan that fix which chunk holds which trajectories (sealed together).
LAYOUT_KEYS = (
    "job",
    "study_sha256",
    "trajectories",
    "chunk_size",
    "chunks",
    "name_digits",
    "region_label",
)


def study_differences(old: Any, new: Any, prefix: str = "") -> list[str]:
    """Dotted paths (with both values) where two resolved config dicts differ."""
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for key in sorted(set(old) | set(new)):
            out += study_differences(old.get(key), new.get(key), f"{prefix}{key}.")
        return out
    return [] if old == new else [f"{prefix.rstrip('.')}: {old!r} in the directory, {new!r} now"]


def _code_difference(stored: dict[str, Any]) -> str:
    """The line for a study whose settings and inputs match but whose fingerprint does not:
    which hpfcan code started it and which one runs now."""
    versions = stored.get("provenance", {}).get("versions", {})

    def build(version: Any, source: Any) -> str:
        return f"hpfcan {version} (code {str(source)[:12] if source else 'not recorded'})"

    then = build(versions.get("hpfcan", "?"), versions.get("hpfcan_source_sha256"))
    now = build(__version__, source_sha256())
    if then == now:
        return f"{now} in both: no setting, input file or code differs that hpfcan can name"
    return (
        f"hpfcan code: {then} in the directory, {now} now; chunks of other code are not "
        "mixed into one study"
    )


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


def _layout_sha256(plan: dict[str, Any]) -> str:
    layout = {key: plan.get(key) for key in LAYOUT_KEYS}
    return hashlib.sha256(json.dumps(layout, sort_keys=True).encode()).hexdigest()


def seal_plan(plan: dict[str, Any]) -> dict[str, Any]:
    """`plan` with its layout seal and an empty digest table."""
    return {**plan, "layout_sha256": _layout_sha256(plan), "files": {}}


@dataclass(frozen=True)
class ChunkState:
    """What verifying the chunk files found: the done chunks and the damaged files."""

    done: frozenset[int]
    damaged: tuple[str, ...]


class ChunkStore:
    """The files of one Monte-Carlo output directory (see the module docstring)."""

    def __init__(self, out_dir: str | Path):
        self.root = Path(out_dir)
        self.chunks_dir = self.root / "chunks"
        self.plan_path = self.chunks_dir / _PLAN
        self.samples_dir = self.root / "samples.parquet"
        self.trajectories_path = self.root / "trajectories.parquet"
        self.manifest_path = self.root / "manifest.json"

    # -- state -------------------------------------------------------------------------------
    def is_complete(self) -> bool:
        """True once the manifest (written last) exists."""
        return self.manifest_path.is_file()

    def has_plan(self) -> bool:
        """True when a run (finished or not) is stored here."""
        return self.plan_path.is_file()

    def is_empty(self) -> bool:
        """True when the directory does not exist or holds nothing but hidden files."""
        if not self.root.exists():
            return True
        return self.root.is_dir() and all(p.name.startswith(".") for p in self.root.iterdir())

    @contextmanager
    def locked(self) -> Iterator[None]:
        """Hold the directory's exclusive lock (:func:`hpfcan.output.marker.directory_lock`).

        A second run on the same directory (a --resume while the first is still going, a
        ``solve --overwrite`` aimed at it) is refused. The lock file is removed once the run is
        complete; a directory this run created is removed again if it failed before planning.
        """
        created = not self.root.exists()
        self.root.mkdir(parents=True, exist_ok=True)
        try:
            with directory_lock(self.root, "montecarlo"):
                yield
        finally:
            if self.is_complete() or (created and not self.has_plan()):
                (self.root / LOCK).unlink(missing_ok=True)
            if created and not self.has_plan():  # failed before it started: leave no trace
                (self.root / MARKER).unlink(missing_ok=True)
                with contextlib.suppress(OSError):
                    self.root.rmdir()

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
        marker = read_marker(self.root)
        if marker is None or marker["kind"] != _KIND or not self.has_plan():
            raise ResultsError(
                f"{self.root}: holds no hpfcan Monte-Carlo run (no .hpfcan marker of kind "
                "montecarlo and chunks/plan.json), so there is nothing to resume; choose "
                "another --out"
            )

    def load_plan(self) -> dict[str, Any]:
        """The stored plan, after checking that its chunk layout is the one that was written."""
        try:
            plan = json.loads(self.plan_path.read_text(encoding="utf-8"))
            sealed = plan["layout_sha256"] == _layout_sha256(plan)
            consistent = plan["chunks"] == -(-plan["trajectories"] // plan["chunk_size"])
            files = isinstance(plan["files"], dict)
        except (ValueError, KeyError, TypeError, ZeroDivisionError) as err:
            raise ResultsError(
                f"{self.plan_path}: is not an hpfcan chunk plan ({err!r}); it was damaged or "
                "edited, so this run cannot be resumed; choose another --out"
            ) from None
        if not (sealed and consistent and files):
            raise ResultsError(
                f"{self.plan_path}: its chunk layout was edited (it no longer matches its "
                "layout_sha256), so the chunks cannot be trusted; restore the file or choose "
                "another --out"
            )
        return plan

    def check_same_study(self, plan: dict[str, Any]) -> dict[str, Any]:
        """Return the stored plan; raise if it belongs to a different study than `plan`."""
        stored = self.load_plan()
        if stored["study_sha256"] != plan["study_sha256"]:
            diff = study_differences(
                {**stored["study"], "input files": stored.get("inputs")},
                {**plan["study"], "input files": plan.get("inputs")},
            )
            listed = "\n  ".join(diff[:8] or [_code_difference(stored)])
            raise ResultsError(
                f"{self.root}: holds a different Monte-Carlo study, so it cannot be resumed "
                f"with these settings:\n  {listed}\nresume with the same CONFIG, input files "
                "and options, or choose another --out"
            )
        return stored

    # -- writing -----------------------------------------------------------------------------
    def create(self, plan: dict[str, Any], cfg: ScenarioConfig) -> dict[str, Any]:
        """Start an empty run: the marker, folders, config.yaml and the sealed plan."""
        write_marker(self.root, _KIND)
        self.chunks_dir.mkdir(parents=True, exist_ok=True)
        self.samples_dir.mkdir(exist_ok=True)
        tmp = _tmp_path(self.root / "config.yaml")
        try:
            write_config(cfg, tmp)
            os.replace(tmp, self.root / "config.yaml")
        finally:
            tmp.unlink(missing_ok=True)
        plan = seal_plan(plan)
        write_json_atomic(plan, self.plan_path)
        return plan

    def add_session(self, plan: dict[str, Any], session: dict[str, Any]) -> dict[str, Any]:
        """Append a session record (backend, workers, start time) to the plan; return the plan."""
        plan.setdefault("sessions", []).append(
            {**session, "started_utc": datetime.now(UTC).isoformat(timespec="seconds")}
        )
        write_json_atomic(plan, self.plan_path)
        return plan

    def _name(self, plan: dict[str, Any], chunk: int) -> str:
        return f"{chunk:0{plan['name_digits']}d}"

    def _chunk_files(self, plan: dict[str, Any], chunk: int) -> tuple[Path, Path]:
        name = self._name(plan, chunk)
        return (
            self.samples_dir / f"part-{name}.parquet",
            self.chunks_dir / f"trajectories-{name}.parquet",
        )

    def _relative(self, path: Path) -> str:
        return path.relative_to(self.root).as_posix()

    def chunk_state(self, plan: dict[str, Any]) -> ChunkState:
        """Verify every chunk file against the plan's digests (see the module docstring).

        Raises a :class:`ResultsError` naming the first foreign or unexpected files.
        """
        expected = {
            self._relative(path)
            for chunk in range(plan["chunks"])
            for path in self._chunk_files(plan, chunk)
        }
        expected.add(self._relative(self.plan_path))
        unexpected = [
            self._relative(path)
            for folder in (self.chunks_dir, self.samples_dir)
            if folder.is_dir()
            for path in sorted(folder.iterdir())
            if not path.name.startswith(".") and self._relative(path) not in expected
        ]
        if unexpected:
            raise ResultsError(
                f"{self.root}: {', '.join(unexpected[:5])}: no chunk of this study has that "
                "name, so hpfcan did not write it here; move it out of the directory and "
                "resume again"
            )
        done, damaged = set(), []
        for chunk in range(plan["chunks"]):
            paths = self._chunk_files(plan, chunk)
            present = [path for path in paths if path.is_file()]
            bad = [path for path in present if not self._verifies(plan, path)]
            damaged += [self._relative(path) for path in bad]
            if len(present) == len(paths) and not bad:
                done.add(chunk)
        return ChunkState(frozenset(done), tuple(damaged))

    def _verifies(self, plan: dict[str, Any], path: Path) -> bool:
        """True when `path` matches its digest in the plan; raise if it is another study's."""
        if file_digest(path) == plan["files"].get(self._relative(path)):
            return True
        try:
            study = read_table_metadata(path).get("study_sha256")
        except ResultsError:
            return False  # unreadable: truncated or corrupt, computed again
        if study != plan["study_sha256"]:
            raise ResultsError(
                f"{path}: belongs to another study (its study hash {str(study)[:12]}... is not "
                f"this directory's {plan['study_sha256'][:12]}...); it was copied in by hand: "
                "move it out of the directory and resume again"
            )
        return False

    def write_chunk(
        self,
        plan: dict[str, Any],
        chunk: int,
        trajectories: pd.DataFrame,
        samples: pd.DataFrame,
        meta: dict[str, Any],
    ) -> None:
        """Both files to temporaries, their digests into the plan, then renamed into place."""
        finals = self._chunk_files(plan, chunk)
        temps = [_tmp_path(path) for path in finals]
        try:
            for frame, tmp, final in zip((samples, trajectories), temps, finals, strict=True):
                write_table(frame, tmp, meta)
                plan["files"][self._relative(final)] = file_digest(tmp)
            write_json_atomic(plan, self.plan_path)
            for tmp, final in zip(temps, finals, strict=True):
                os.replace(tmp, final)
        finally:
            for tmp in temps:
                tmp.unlink(missing_ok=True)

    def read_trajectories(self, plan: dict[str, Any]) -> pd.DataFrame:
        """All chunk rows in chunk order (every chunk must be done)."""
        frames = [pd.read_parquet(self._chunk_files(plan, k)[1]) for k in range(plan["chunks"])]
        return pd.concat(frames, ignore_index=True)

    def finish(
        self,
        plan: dict[str, Any],
        trajectories: pd.DataFrame,
        meta: dict[str, Any],
        manifest: dict[str, Any],
    ) -> None:
        """trajectories.parquet, manifest.json (the completion marker), then the seal."""
        write_table_atomic(trajectories, self.trajectories_path, meta)
        write_json_atomic(manifest, self.manifest_path)
        self.tidy()
        names = {"config.yaml", "trajectories.parquet", "manifest.json", *plan["files"]}
        names.add(self._relative(self.plan_path))
        earlier = (read_marker(self.root) or {"files": {}})["files"]  # e.g. what plot wrote
        names |= {name for name in earlier if (self.root / name).is_file()}
        seal(self.root, _KIND, names)

    def verify_complete(self) -> list[str]:
        """Problems of a complete run (empty when every sealed file verifies, nothing stray)."""
        return verify_seal(self.root, strict_folders=("chunks", "samples.parquet"))

    def reopen(self) -> None:
        """Turn a complete but damaged run back into an unfinished one (its chunks are kept).

        The marker keeps its seal until :meth:`finish` seals the repaired run (with what
        `hpfcan plot` had added to it).
        """
        if not self.has_plan():
            raise ResultsError(
                f"{self.root}: is damaged and holds no chunks/plan.json to repair it from; "
                "run the study again into a new --out"
            )
        self.manifest_path.unlink(missing_ok=True)
        self.trajectories_path.unlink(missing_ok=True)

    def tidy(self) -> None:
        """Remove hidden temporaries left by killed writers (never the lock or the marker)."""
        for folder in (self.root, self.chunks_dir, self.samples_dir):
            for path in folder.glob(".*.tmp"):
                path.unlink(missing_ok=True)

    def read_manifest(self) -> dict[str, Any]:
        """The manifest of a complete run."""
        try:
            return json.loads(self.manifest_path.read_text(encoding="utf-8"))
        except ValueError as err:
            raise ResultsError(f"{self.manifest_path}: is not valid JSON ({err})") from None
