"""The harness of the hostile-input corpus (``tests/cli/test_cli_corpus.py``).

:class:`Server` runs ``ddbsc`` commands in forked children of a warmed process
(``tests/cli_server.py``), each in a fresh folder, within a time and a memory bound, and
returns an :class:`Outcome`; :func:`assert_promise` checks what the README promises for
any input: exit code 0, 1, 2, 130 or 143, at most one ``ddbsc: error: ...`` line and no
traceback, and nothing written outside the case's folder.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent

#: Bounds of one case: wall seconds, address space (bytes).
TIMEOUT_S = 60.0
MEMORY = 4 * 1024**3

#: The exit codes a command may end with (docs/troubleshooting.md).
EXIT_CODES = {0, 1, 2, 130, 143}


@dataclass
class Outcome:
    """How one command ended."""

    argv: list[str]
    code: int
    out: str
    err: str
    seconds: float
    maxrss_mb: float
    timed_out: bool
    root: Path = field(repr=False)
    #: Top-level packages the command imported (the server had not).
    imported: list[str] = field(default_factory=list)

    def describe(self) -> str:
        return (
            f"ddbsc {' '.join(self.argv)!s:.300}\n  exit {self.code} in {self.seconds:.2f} s, "
            f"{self.maxrss_mb:.0f} MB, timed out: {self.timed_out}\n  stderr: {self.err[-2000:]}"
        )


class Server:
    """A ``tests/cli_server.py`` process; :meth:`run` sends it one command."""

    def __init__(self, folder: Path):
        self.folder = folder
        warm = folder / "warm"
        warm.mkdir(parents=True, exist_ok=True)
        self.proc = subprocess.Popen(
            [sys.executable, str(HERE / "cli_server.py"), str(warm)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=open(folder / "server.log", "w"),  # noqa: SIM115 - closed with the process
            text=True,
            cwd=HERE.parent,
            # SIGINT as in a foreground shell: a test run started in the background
            # inherits it ignored, and ddbsc keeps an ignored SIGINT ignored (by design)
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
        )
        ready = self.proc.stdout.readline()
        if not ready:
            raise RuntimeError(
                f"the corpus server did not start: {(folder / 'server.log').read_text()}"
            )
        self.count = 0

    def run(
        self,
        argv: list[str],
        *,
        setup=None,
        env: dict | None = None,
        unset: tuple[str, ...] = (),
        timeout: float = TIMEOUT_S,
        memory: int = MEMORY,
        signal_when: tuple[str, int] | None = None,
    ) -> Outcome:
        """Run ``ddbsc argv`` in a fresh folder ``ROOT/work`` (``setup(work)`` prepares it).

        ``signal_when=(PATH, SIGNUM)`` sends SIGNUM once ``work/PATH`` exists."""
        self.count += 1
        root = self.folder / f"case{self.count:04d}"
        work = root / "work"
        work.mkdir(parents=True)
        if setup is not None:
            setup(work)
        request = {
            "argv": [str(a) for a in argv],
            "cwd": str(work),
            "stdout": str(root / "stdout"),
            "stderr": str(root / "stderr"),
            "imported": str(self.folder / f"case{self.count:04d}.imported.json"),
            "timeout": timeout,
            "memory": memory,
            "env": env or {},
            "unset": list(unset),
            "signal": list(signal_when) if signal_when else None,
        }
        self.proc.stdin.write(json.dumps(request) + "\n")
        self.proc.stdin.flush()
        answer = json.loads(self.proc.stdout.readline())
        imported = Path(request["imported"])
        answer["imported"] = json.loads(imported.read_text()) if imported.exists() else []
        with open(self.folder / "cases.jsonl", "a") as log:  # for a campaign's figures
            log.write(json.dumps({"argv": request["argv"]} | answer) + "\n")
        return Outcome(
            argv=request["argv"],
            code=answer["code"],
            out=(root / "stdout").read_text(errors="replace"),
            err=(root / "stderr").read_text(errors="replace"),
            seconds=answer["seconds"],
            maxrss_mb=answer["maxrss_kb"] / 1024,
            timed_out=answer["timed_out"],
            root=root,
            imported=answer["imported"],
        )

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def error_lines(text: str) -> list[str]:
    """Lines that report an error (``ddbsc: error: ...``, argparse's ``PROG: error: ...``),
    not the usage text, whose ``--log-level {..., error}`` holds the word."""
    return [line for line in text.splitlines() if ": error:" in line or "Error" in line]


def assert_promise(outcome: Outcome, codes=EXIT_CODES) -> None:
    """Exit code in ``codes``, no traceback, at most one error line (the last line of stderr,
    ``ddbsc: error: ...`` or argparse's usage error), nothing written beside ``work``."""
    what = outcome.describe()
    assert not outcome.timed_out, what
    assert outcome.code in codes, what
    assert "Traceback" not in outcome.err and "Traceback" not in outcome.out, what
    errors = error_lines(outcome.err)
    assert len(errors) <= 1, what
    if outcome.code in (1, 2):
        last = outcome.err.strip().splitlines()[-1] if outcome.err.strip() else ""
        assert last.startswith("ddbsc: error: ") or ": error: " in last, what
        if errors:
            assert errors[0] == last, what
    outside = sorted(p.name for p in outcome.root.iterdir())
    assert outside == ["stderr", "stdout", "work"], (outside, what)


def tree(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (following no link) and its contents."""
    out = {}
    for dirpath, _, files in os.walk(folder):
        for name in files:
            path = Path(dirpath) / name
            if not path.is_symlink():
                out[str(path.relative_to(folder))] = path.read_bytes()
    return out


__all__ = ["EXIT_CODES", "MEMORY", "Outcome", "Server", "TIMEOUT_S", "assert_promise", "tree"]
