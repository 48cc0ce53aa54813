"""The attack corpus' arena and checks (issue 14: bad input never costs memory, data or a traceback).

An :class:`Arena` is a folder of small valid inputs (a lat-long probe in RGBE and EXR, an
exposure bracket, fisheye and mirror-ball photos, an SH file, an OBJ) that an attack copies and
breaks.  :func:`attack_inprocess` runs the command line through :func:`relightviewer.cli.main`
(fast: no interpreter start); :func:`attack_subprocess` runs ``python -m relightviewer`` in a
child under a memory limit (``RLIMIT_AS``) and a timeout and reports the child's peak resident
memory.  :meth:`Arena.assert_clean` is the one verdict: exit 2, one line on stderr naming the
command and no traceback, no file or folder added, removed or changed in the arena (so no partial
output, no leftover temporary file and no empty output folder), special files intact.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import resource
import stat
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["Arena", "Outcome", "expand_argv", "attack_inprocess", "attack_subprocess", "attack_batch", "unprivileged",
           "MEMORY_LIMIT", "TIME_LIMIT"]

#: Address-space limit of an attacked child (the goal: peak memory under 1 GB).
MEMORY_LIMIT = 1 << 30
#: Wall-clock limit of one attack in seconds.
TIME_LIMIT = 60.0

ROOT = Path(__file__).resolve().parents[2]


@dataclass
class Outcome:
    """What one attack produced: exit status, output text, peak memory (bytes) and time (s)."""

    rc: int
    out: str
    err: str
    peak: int = 0
    wall: float = 0.0


def _digest(path: Path) -> str:
    st = path.lstat()
    if not stat.S_ISREG(st.st_mode):
        return f"special:{stat.S_IFMT(st.st_mode)}"
    return hashlib.sha1(path.read_bytes()).hexdigest()


class Arena:
    """A folder of small valid inputs, snapshotted so that an attack's side effects show."""

    def __init__(self, root: Path):
        from relightviewer.imageio import write_image

        self.root = Path(root)
        d = self.root
        h = 16
        yy, xx = np.mgrid[0:h, 0 : 2 * h].astype(np.float32)
        probe = np.stack([0.2 + xx / (2 * h), 0.3 + yy / h, 0.5 + 0 * xx], axis=-1).astype(np.float32)
        probe[2, 5] = 40.0  # a small sun
        write_image(d / "probe.hdr", probe)
        write_image(d / "probe.exr", probe)
        rng = np.random.default_rng(3)
        photo = (rng.random((24, 32, 3)) * 200 + 20).astype(np.uint8)
        write_image(d / "photo.png", photo)
        # a three-exposure bracket with a list file
        for k, t in enumerate((1 / 100, 1 / 25, 1 / 6)):
            codes = np.clip(np.rint(255 * np.clip(photo / 255.0 * t * 25, 0, 1) ** (1 / 2.2)), 0, 255)
            write_image(d / f"exp_{k}.png", codes.astype(np.uint8))
        (d / "times.txt").write_text("exp_0.png 1/100\nexp_1.png 1/25\nexp_2.png 1/6\n")
        # a mirror-ball photo (a bright disk on black) and a fisheye frame
        yy, xx = np.mgrid[0:33, 0:33]
        ball = ((xx - 16) ** 2 + (yy - 16) ** 2 <= 15**2)[..., None] * np.array([180, 170, 160], np.uint8)
        write_image(d / "ball.png", ball.astype(np.uint8))
        yy, xx = np.mgrid[0:40, 0:40]
        fish = ((xx - 20) ** 2 + (yy - 20) ** 2 <= 18**2)[..., None] * np.array([120, 140, 160], np.uint8)
        write_image(d / "fish.png", fish.astype(np.uint8))
        (d / "box.obj").write_text(
            "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
            "f 1 2 3 4\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n"
        )
        self.ro = d / "readonly"
        self.ro.mkdir()
        self.snapshot()

    @classmethod
    @contextlib.contextmanager
    def world(cls):
        """An arena in a fresh folder that user ``nobody`` can read (for :func:`unprivileged`), removed after."""
        import shutil

        root = Path(tempfile.mkdtemp(prefix="rv-attack-"))
        try:
            os.chmod(root, 0o755)
            yield cls(root)
        finally:
            os.chmod(root / "readonly", 0o755)
            shutil.rmtree(root)

    def __truediv__(self, name: str) -> Path:
        return self.root / name

    def add(self, name: str, data: bytes | str) -> Path:
        """A (bad) input file made by the attack, included in the snapshot."""
        p = self.root / name
        p.write_bytes(data.encode("latin-1") if isinstance(data, str) else data)
        self.snapshot()
        return p

    def add_image(self, name: str, image, **options) -> Path:
        from relightviewer.imageio import write_image

        write_image(self.root / name, image, **options)
        self.snapshot()
        return self.root / name

    def snapshot(self) -> None:
        """Record every file (recursively) as it is now: the state an attack must leave."""
        os.chmod(self.ro, 0o755)
        self._state = self._scan()
        os.chmod(self.ro, 0o555)

    def _scan(self) -> dict[str, str]:
        out = {}
        for p in sorted(self.root.rglob("*")):
            if p.is_dir() and not p.is_symlink():
                out[str(p.relative_to(self.root)) + "/"] = "folder"  # a folder left behind is a leftover too
                continue
            out[str(p.relative_to(self.root))] = _digest(p)
        return out

    def changes(self) -> list[str]:
        now = self._scan()
        added = sorted(set(now) - set(self._state))
        gone = sorted(set(self._state) - set(now))
        changed = sorted(k for k in set(now) & set(self._state) if now[k] != self._state[k])
        return [f"added {k}" for k in added] + [f"removed {k}" for k in gone] + [f"changed {k}" for k in changed]

    def assert_clean(self, outcome: Outcome, match: str | None = None, *, status: int = 2,
                     late: bool = False) -> str:
        """The verdict: exit ``status``, one error line naming the command (matching ``match``),
        no traceback, no change to the arena.  Returns the error line.

        The error must come before any work (no progress line before it: every option and output
        is checked up front) unless ``late``: a problem only the input's pixels show."""
        import re

        lines = [ln for ln in outcome.err.strip().splitlines() if ln.strip()]
        assert "Traceback" not in outcome.err, outcome.err[-3000:]
        assert outcome.rc == status, (outcome.rc, outcome.err[-2000:], outcome.out[-500:])
        errors = [ln for ln in lines if ": error: " in ln]
        assert len(errors) == 1 and errors[0].startswith("relightviewer "), lines
        others = [ln for ln in lines if ": warning: " not in ln and ": error: " not in ln]
        if late:
            others = [ln for ln in others if not re.match(r"^[a-z ]+: +\d+\.\d% ", ln)]
        assert not others, lines  # only one-line warnings besides the error
        if match is not None:
            assert re.search(match, errors[0]), errors[0]
        assert not self.changes(), self.changes()
        assert outcome.wall < TIME_LIMIT, outcome.wall
        return errors[0]


def expand_argv(arena: Arena, argv: list[str]) -> list[str]:
    """A case's ``argv`` with its arena names filled in: ``{d}`` is the arena folder, ``{name}`` an
    arena file, ``{name}/rest`` a path below one."""
    out = []
    for a in argv:
        a = a.replace("{d}", str(arena.root))
        if a.startswith("{") and a.endswith("}"):
            a = str(arena / a[1:-1])
        elif "{" in a and "}/" in a:  # {name}/rest
            name, rest = a[1:].split("}", 1)
            a = str(arena / name) + rest
        out.append(a)
    return out


@contextlib.contextmanager
def unprivileged():
    """Run the block as user ``nobody`` when the tests run as root (a read-only folder is writable
    for root, so a "not writable" attack needs an ordinary user); a no-op otherwise.

    Only the effective ids change (``seteuid``), so they are restored on the way out; the files
    the block touches must be reachable by ``nobody`` (:meth:`Arena.world`).
    """
    if os.geteuid() != 0:
        yield
        return
    os.setegid(65534)
    os.seteuid(65534)
    try:
        yield
    finally:
        os.seteuid(0)
        os.setegid(0)


def attack_inprocess(argv: list[str], capsys) -> Outcome:
    """Run ``relightviewer ARGV`` in this process through :func:`relightviewer.cli.main`."""
    import signal

    from relightviewer.cli import main

    def _hang(signum, frame):
        raise AssertionError(f"relightviewer {' '.join(map(str, argv))}: still running after {TIME_LIMIT} s")

    capsys.readouterr()
    old = signal.signal(signal.SIGALRM, _hang)  # a blocking read (a FIFO) fails the test, not the run
    signal.alarm(int(TIME_LIMIT))
    t = time.perf_counter()
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse errors
        rc = exc.code if isinstance(exc.code, int) else 2
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    wall = time.perf_counter() - t
    cap = capsys.readouterr()
    return Outcome(rc, cap.out, cap.err, 0, wall)


def _limit(nbytes: int):
    def pre() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (nbytes, nbytes))

    return pre


def _wait_with_peak(p: subprocess.Popen, start: float, timeout: float, what: str):
    """Wait for child ``p`` (started at ``perf_counter() == start``) with ``os.wait4`` — its own
    peak resident set — killing it after ``timeout`` s; returns ``(status, rusage)``."""
    while True:
        pid, status, usage = os.wait4(p.pid, os.WNOHANG)
        if pid:
            return status, usage
        if time.perf_counter() - start > timeout:
            p.kill()
            os.wait4(p.pid, 0)
            raise AssertionError(f"{what}: still running after {timeout} s")
        time.sleep(0.02)


def attack_subprocess(argv: list[str], *, memory: int = MEMORY_LIMIT, timeout: float = TIME_LIMIT,
                      env: dict | None = None, cwd: Path | None = None) -> Outcome:
    """Run ``python -m relightviewer ARGV`` in a child limited to ``memory`` bytes of address
    space and ``timeout`` seconds; ``peak`` is the child's maximum resident set in bytes."""
    child_env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1",
                     PYTHONPATH=str(ROOT), **(env or {}))
    if not (env and "RELIGHTVIEWER_MEMORY_LIMIT" in env):
        child_env.pop("RELIGHTVIEWER_MEMORY_LIMIT", None)
    with tempfile.TemporaryFile() as fout, tempfile.TemporaryFile() as ferr:
        t = time.perf_counter()
        p = subprocess.Popen([sys.executable, "-m", "relightviewer", *map(str, argv)], stdout=fout, stderr=ferr,
                             stdin=subprocess.DEVNULL, env=child_env, cwd=cwd, preexec_fn=_limit(memory))
        status, usage = _wait_with_peak(p, t, timeout, f"relightviewer {' '.join(map(str, argv))}")
        wall = time.perf_counter() - t
        p.returncode = os.waitstatus_to_exitcode(status)
        fout.seek(0)
        ferr.seek(0)
        out, err = fout.read(), ferr.read()
    return Outcome(p.returncode, out.decode(errors="replace"), err.decode(errors="replace"),
                   usage.ru_maxrss * 1024, wall)


# The child of attack_batch: plays each command line of a JSON list through cli.main with its own
# stderr/stdout, and prints one JSON list of [rc, out, err, wall] back.
_BATCH_CHILD = r"""
import contextlib, io, json, sys, time
from relightviewer.cli import main
results = []
for argv in json.load(sys.stdin):
    out, err = io.StringIO(), io.StringIO()
    t = time.perf_counter()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(argv)
        except SystemExit as exc:
            rc = exc.code if isinstance(exc.code, int) else 2
        except BaseException:
            import traceback
            traceback.print_exc(file=err)
            rc = 1
    results.append([rc, out.getvalue(), err.getvalue(), time.perf_counter() - t])
sys.__stdout__.write(json.dumps(results))
"""


def attack_batch(argvs: list[list[str]], *, memory: int = MEMORY_LIMIT, timeout: float = TIME_LIMIT) -> list[Outcome]:
    """Play several attacks in **one** child process under ``memory`` bytes of address space (so the
    interpreter starts once); each :class:`Outcome` carries the child's peak resident memory."""
    import json

    child_env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1",
                     PYTHONPATH=str(ROOT))
    child_env.pop("RELIGHTVIEWER_MEMORY_LIMIT", None)
    with tempfile.TemporaryFile() as fin, tempfile.TemporaryFile() as fout, tempfile.TemporaryFile() as ferr:
        fin.write(json.dumps([[str(a) for a in argv] for argv in argvs]).encode())
        fin.seek(0)
        t = time.perf_counter()
        p = subprocess.Popen([sys.executable, "-c", _BATCH_CHILD], stdin=fin, stdout=fout, stderr=ferr,
                             env=child_env, preexec_fn=_limit(memory))
        status, usage = _wait_with_peak(p, t, timeout, "attack batch")
        fout.seek(0)
        ferr.seek(0)
        text, errors = fout.read().decode(errors="replace"), ferr.read().decode(errors="replace")
    rc = os.waitstatus_to_exitcode(status)
    assert rc == 0 and text, f"the attack batch died (status {rc}): {errors[-3000:]}"
    peak = usage.ru_maxrss * 1024
    return [Outcome(r[0], r[1], r[2] + (errors if i == 0 else ""), peak, r[3]) for i, r in enumerate(json.loads(text))]
