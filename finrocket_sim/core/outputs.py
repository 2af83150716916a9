"""Output folders that are never stale, mixed or half-written, and names that stay names.

The rule (docs/reliability.md): a command writes its whole output into a hidden staging
folder beside the final one (``out/run/.x.partial-PID``) and, once every file is there,
swaps it in for the previous output of the same command as a whole. An interrupted or
failed command leaves the previous output untouched and its staging folder removed; a
folder that holds anything else (files without a ``manifest.json``, or another command's
output) is never replaced: the command refuses it before doing any work.

One writer at a time: a command holds ``out/run/.x.lock`` (an advisory ``flock``) from the
moment it opens its staging folder to its swap, and a second command given the same
folder is refused with one line naming the first (`writer_lock`). Only regular files are
ever replaced (`check_replaceable`): a device, a FIFO or a folder at a file's path is
refused before any work, so ``--out /dev/null`` never replaces ``/dev/null``. Temporary
files of a killed command (``.name.partial-PID.mp4``) are removed by the next command that
writes beside them (`staging_file`).

``manifest.json`` in every output folder says what was written (name, bytes, SHA-256),
by which command and version, from which inputs, and whether it is complete; a reader
(`read_manifest`, `check_input`) refuses an input its manifest calls incomplete.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import glob
import hashlib
import json
import os
import re
import shutil
import signal
import sys
import threading
import time
from pathlib import Path

from finrocket_sim.core import jsonio
from finrocket_sim.core.errors import UserError
from finrocket_sim.core.version import __version__

__all__ = ["MANIFEST", "OutputFolder", "check_input", "check_replaceable", "default_out",
           "read_manifest", "remove_dead_leftovers", "replace_file", "safe_name",
           "sha256_of", "staging_file", "writer_lock"]

MANIFEST = "manifest.json"
FORMAT = "finrocket-output-manifest"
_PARTIAL = ".partial-"
_OLD = ".old-"
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")
_MAX_NAME = 80  # well under any file system's 255-byte name limit, with room for suffixes


def safe_name(text: str, *, fallback: str = "unnamed") -> str:
    """A single file-name component made from free text (a scenario's ``name``, a label).

    Letters, digits, ``.``, ``_`` and ``-`` are kept; every other run of characters
    (``/``, ``\\``, spaces, ``:``, control characters) becomes one ``_``, and so does a
    run of dots; leading dots are dropped, so the result is never ``.``, ``..`` or a
    hidden name. Empty -> fallback.
    """
    name = _UNSAFE.sub("_", str(text))
    name = re.sub(r"_{2,}", "_", re.sub(r"\.{2,}", "_", name))  # no '..' left anywhere
    name = name.lstrip(".")[:_MAX_NAME].rstrip(".")
    return name or fallback


def default_out(command: str, name: str) -> Path:
    """The one default layout: ``out/<command>/<name>`` (name made safe)."""
    return Path("out") / safe_name(command) / safe_name(name)


def sha256_of(path: str | Path) -> str:
    """The SHA-256 of a file's bytes (hex), read in blocks of 1 MiB."""
    h = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True
    return True


@contextlib.contextmanager
def _signals_held():
    """Hold SIGINT and SIGTERM for the few renames of a commit (POSIX, main thread), so
    that Ctrl-C cannot land between taking the old output away and putting the new one."""
    held = (hasattr(signal, "pthread_sigmask")
            and threading.current_thread() is threading.main_thread())
    if held:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        if held:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)


class writer_lock:  # noqa: N801  (used like a function: `with writer_lock(...)`)
    """One writer per output folder: an exclusive ``flock`` on ``.NAME.lock`` beside it,
    taken without waiting; a second writer gets a UserError naming the holder. The lock
    ends with the process (a killed command holds nothing); the lock file is removed on
    release (a writer that locked a file just removed retries on the new one)."""

    def __init__(self, final: str | Path, command: str) -> None:
        self.final = Path(final)
        self.command = command
        self.path = self.final.parent / f".{self.final.name}.lock"
        self._fd: int | None = None

    def acquire(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        while self._fd is None:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0),
                         0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                holder = os.pread(fd, 200, 0).decode("utf-8", "replace").strip()
                os.close(fd)
                if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise
                raise UserError(f"--out {self.final} is being written by another "
                                f"finrocket-sim command ({holder or 'starting'}); wait for "
                                "it to end or choose another --out folder") from None
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if not same:  # its holder removed it between our open and our lock
                os.close(fd)
                continue
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"pid {os.getpid()}, `{self.command}`\n".encode(), 0)
            self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            with contextlib.suppress(OSError):
                self.path.unlink()  # still locked: nobody holds the name meanwhile
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> writer_lock:
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def check_replaceable(path: str | Path, what: str = "--out") -> Path:
    """Refuse (UserError) a path that exists and is not a regular file: a device, a FIFO,
    a socket or a folder is never replaced by a file (run as root, a rename would)."""
    path = Path(path)
    if path.exists() and not path.is_file():
        kind = "a directory" if path.is_dir() else "not a regular file (a device, FIFO or socket)"
        raise UserError(f"{what} {path} is {kind}; give the path of a regular file to write")
    return path


def read_manifest(folder: str | Path) -> dict | None:
    """The manifest of an output folder; None when it has none (or it is unreadable)."""
    path = Path(folder) / MANIFEST
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) and doc.get("format") == FORMAT else None


def check_input(path: str | Path) -> list[str]:
    """Refuse an input file its folder's manifest calls incomplete (UserError); return
    warnings for one the manifest does not list or that changed since it was written."""
    path = Path(path)
    man = read_manifest(path.parent)
    if man is None:
        return []
    if not man.get("complete", False):
        raise UserError(f"{path}: the folder's {MANIFEST} says its output is incomplete "
                        f"({man.get('reason') or 'the command did not finish'}); run "
                        f"`{man.get('command', 'the command')}` again")
    listed = {f.get("name"): f for f in man.get("files", []) if isinstance(f, dict)}
    entry = listed.get(path.name)
    if entry is None:
        return [f"{path}: not listed in its folder's {MANIFEST}: not written by "
                f"`{man.get('command')}` there"]
    try:
        if path.stat().st_size != entry.get("bytes") or sha256_of(path) != entry.get("sha256"):
            return [f"{path}: changed since `{man.get('command')}` wrote it"]
    except OSError:
        pass
    return []


class OutputFolder:
    """The staging folder of one command's output, swapped in whole by `commit`.

    Use as a context manager: files are written under ``.path`` (the staging folder);
    leaving the block normally commits, an exception (a failed check, Ctrl-C, SIGTERM)
    discards the staging folder and keeps the previous output.

    Args:
        final: The output folder the user sees.
        command: The command line's name of the command (``run``, ``rig replay``).
        inputs: Input files the output was made from (hashed into the manifest).
        settings: JSON-ready options worth recording (the command's arguments).
    """

    # Called as finisher(staging_folder, command) once the command's own files are written
    # and before the manifest: what every output gets besides them (its report page).
    # Registered by the layer above (the CLI), so this module imports nothing of it.
    finishers: list = []

    def __init__(self, final: str | Path, command: str, *, inputs=(), settings=None) -> None:
        # a link to a folder: replace the folder it names, not the link
        self.final = Path(final).resolve() if Path(final).is_symlink() else Path(final)
        self.command = command
        self.inputs = [Path(p) for p in inputs]
        self.settings = dict(settings or {})
        self.path: Path | None = None
        self.committed = False
        self._lock = writer_lock(self.final, command)
        self._check_final()

    # -- before any work -------------------------------------------------------------
    def _check_final(self) -> None:
        final = self.final
        if final.exists() and not final.is_dir():
            raise UserError(f"--out {final} is an existing file, not a folder; choose a "
                            "folder")
        if final.is_dir():
            try:
                contents = [p.name for p in final.iterdir()]
            except OSError as exc:
                raise UserError(f"--out {final}: cannot read the folder ({exc.strerror}); "
                                "choose a readable folder") from None
            man = read_manifest(final)
            if contents and man is None:
                raise UserError(f"--out {final} already holds files that no finrocket-sim "
                                f"command wrote (no {MANIFEST}); choose a new or empty folder")
            if man is not None and man.get("command") != self.command:
                raise UserError(f"--out {final} holds the output of `finrocket-sim "
                                f"{man.get('command')}`; choose another folder for "
                                f"`{self.command}`")

    def __enter__(self) -> OutputFolder:
        self.open()
        return self

    def open(self) -> Path:
        """Create the staging folder (and the final one's parent): the first write, done
        before the command's work so an unwritable place fails at once."""
        parent = self.final.parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
            self._lock.acquire()
            self._check_final()  # again, under the lock: another writer may have finished
            self._recover(parent)
            self.path = parent / f".{self.final.name}{_PARTIAL}{os.getpid()}"
            if self.path.exists():
                shutil.rmtree(self.path)
            self.path.mkdir()
        except OSError as exc:
            raise UserError(f"--out {self.final}: cannot create the folder "
                            f"({exc.strerror or exc}); choose a writable folder") from None
        # a staging folder found after a hard kill says it is incomplete
        self._write_manifest(complete=False, reason="the command was still running")
        return self.path

    def _recover(self, parent: Path) -> None:
        """Tidy what a killed earlier command left: put back an old output taken away for
        a swap that never finished; remove dead staging folders."""
        stem = f".{self.final.name}"
        for p in parent.iterdir():
            for marker in (_PARTIAL, _OLD):
                tail = p.name[len(stem):]
                if not p.name.startswith(stem) or not tail.startswith(marker):
                    continue
                pid = tail[len(marker):]
                if not pid.isdigit() or (_pid_alive(int(pid)) and int(pid) != os.getpid()):
                    continue
                if marker == _OLD and not self.final.exists():
                    os.replace(p, self.final)
                else:
                    shutil.rmtree(p, ignore_errors=True)

    # -- while writing -----------------------------------------------------------------
    def file(self, name: str) -> Path:
        """Where to write ``name`` (inside the staging folder)."""
        if self.path is None:
            raise RuntimeError("OutputFolder.open() first")
        return self.path / name

    def shown(self, path: str | Path) -> Path:
        """The final path of a file written in the staging folder (for messages)."""
        path = Path(path)
        if self.path is not None and path.is_relative_to(self.path):
            return self.final / path.relative_to(self.path)
        return path

    # -- the end -----------------------------------------------------------------------
    def _files(self) -> list[dict]:
        out = []
        for p in sorted(self.path.rglob("*")):
            if p.is_file() and p.name != MANIFEST:
                out.append({"name": p.relative_to(self.path).as_posix(),
                            "bytes": p.stat().st_size, "sha256": sha256_of(p)})
        return out

    def _write_manifest(self, *, complete: bool, reason: str = "") -> None:
        inputs = []
        for p in self.inputs:
            entry = {"path": str(p)}
            with contextlib.suppress(OSError):
                entry["sha256"] = sha256_of(p)
            inputs.append(entry)
        doc = {"format": FORMAT, "command": self.command, "version": __version__,
               "argv": sys.argv[1:], "settings": self.settings, "inputs": inputs,
               "written_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
               "complete": complete, "files": self._files() if complete else []}
        if reason:
            doc["reason"] = reason
        tmp = self.path / f".{MANIFEST}.tmp"
        tmp.write_text(jsonio.dumps(doc, indent=2) + "\n", encoding="utf-8")
        os.replace(tmp, self.path / MANIFEST)

    def commit(self) -> Path:
        """Run the finishers, write the manifest and swap the staging folder in for the
        previous output (a finisher that fails discards the staging folder)."""
        try:
            for finish in self.finishers:
                finish(self.path, self.command)
        except BaseException:
            self.discard()
            raise
        self._write_manifest(complete=True)
        old = self.final.parent / f".{self.final.name}{_OLD}{os.getpid()}"
        with _signals_held():
            if self.final.exists():
                os.replace(self.final, old)
            os.replace(self.path, self.final)
        shutil.rmtree(old, ignore_errors=True)
        self._lock.release()
        self.committed = True
        return self.final

    def discard(self) -> None:
        """Remove the staging folder; the previous output stays as it was."""
        if self.path is not None and self.path.exists():
            shutil.rmtree(self.path, ignore_errors=True)
        self._lock.release()

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
            return
        self.discard()
        if (isinstance(exc, OSError) and exc.filename is None
                and not isinstance(exc, (ConnectionError, TimeoutError))):
            # a write on an open file (a full disk) names no file: name the output
            raise OSError(exc.errno, exc.strerror or str(exc), str(self.final)) from None


def staging_file(final: str | Path) -> Path:
    """A temporary name beside ``final`` with the same suffix (an encoder may choose its
    format by the suffix), for `replace_file` to rename into place. Temporary files of the
    same name left by a killed command (its PID no longer alive) are removed first."""
    final = check_replaceable(final)
    stem = f".{final.stem}{_PARTIAL}"
    remove_dead_leftovers(final.parent, stem, final.suffix)
    return final.with_name(f"{stem}{os.getpid()}{final.suffix}")


def remove_dead_leftovers(folder: str | Path, prefix: str, suffix: str = "") -> None:
    """Remove what killed processes left in ``folder`` under ``prefix`` + PID (+ anything
    not starting with a digit) + ``suffix``: files and folders whose PID is not alive."""
    with contextlib.suppress(OSError):
        for p in Path(folder).glob(f"{glob.escape(prefix)}*{glob.escape(suffix)}"):
            rest = p.name[len(prefix):len(p.name) - len(suffix)]
            pid = re.match(r"\d+", rest)
            if pid is None or _pid_alive(int(pid.group())) or p.is_symlink():
                continue
            if p.is_dir():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)


def replace_file(tmp: str | Path, final: str | Path) -> Path:
    """Rename a finished temporary file onto its final name (atomic on one file system);
    a final path that is not a regular file is refused and the temporary file removed."""
    try:
        check_replaceable(final)
    except UserError:
        Path(tmp).unlink(missing_ok=True)
        raise
    with _signals_held():
        os.replace(tmp, final)
    return Path(final)
