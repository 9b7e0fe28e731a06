"""The installed hpfcan version (``0.0.0+unknown`` in a source tree that is not installed), and
the digest of the package's own files, which tells two builds of one version apart."""

import functools
import hashlib
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

try:
    __version__ = version("hpfcan")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__", "source_sha256"]

_PACKAGE = Path(__file__).resolve().parent


@functools.cache
def source_sha256() -> str:
    """SHA-256 of the package's code and data: every ``*.py`` file under ``hpfcan/`` and every
    file under ``hpfcan/data/``, names (relative, in sorted order) and contents.

    The version number is the same for every commit of a development tree (an editable
    install says 0.1.0 throughout), so outputs record this digest too, and a Monte-Carlo study
    resumes only with the code that started it. Compiled caches (``__pycache__``) are left out.
    """
    files = set(_PACKAGE.rglob("*.py")) | {
        path for path in (_PACKAGE / "data").rglob("*") if path.is_file()
    }
    digest = hashlib.sha256()
    for path in sorted(p for p in files if "__pycache__" not in p.parts):
        data = path.read_bytes()
        name = path.relative_to(_PACKAGE).as_posix().encode()
        digest.update(b"%d:%s%d:" % (len(name), name, len(data)))
        digest.update(data)
    return digest.hexdigest()
