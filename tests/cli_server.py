"""A fork server for the hostile-input corpus: runs ``ddbsc`` commands with time and memory bounds.

Started by :class:`cli_corpus.Server` as ``python tests/cli_server.py``. It imports the
``ddbsc`` command and warms the engine once (the compiled kernels, the scene loader), then
reads one JSON request per line on stdin and answers one JSON line on stdout. For each
request it forks a child that, like the ``ddbsc`` console script, calls
``ddbsc.cli.main(argv)`` in the request's folder, with:

- its address space bounded (``RLIMIT_AS``: a MemoryError instead of a swapping machine),
- its wall time bounded (the server kills it at the deadline and says so),
- its stdout and stderr in files, and an exception escaping ``main`` printed as the
  interpreter would (``Traceback ...``) with exit code 1.

The answer holds the exit code (or the signal), the seconds taken and the child's peak
resident memory (``wait4``). Forking a warmed process makes a case cost what the command
costs, not an interpreter start (about 1.5 s here): the child writes the top-level packages
it had to import to the request's ``imported`` file.

Request: ``{"argv": [...], "cwd": DIR, "stdout": FILE, "stderr": FILE, "imported": FILE,
"timeout": S, "memory": BYTES, "env": {...}, "signal": [PATH, SIGNUM] or null}``: with
``signal``, SIGNUM is sent to the child once PATH (relative to DIR) exists.
"""

from __future__ import annotations

import contextlib
import json
import os
import resource
import signal
import sys
import time
import traceback

# One thread for the linear algebra: a forked child must not inherit a half-held lock of a
# thread pool that does not exist in it.
for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(name, "1")


def warm_up(folder: str) -> None:
    from ddbsc.cli import main

    for scene in ("experiment-1", "hair"):
        code = main(["run", scene, "--steps", "2", "-q", "-o", os.path.join(folder, scene)])
        assert code == 0, code


def child(request: dict) -> None:
    """The forked child: bounds, redirections, then the command (never returns)."""
    code = 1
    loaded = set(sys.modules)
    try:
        os.chdir(request["cwd"])
        memory = int(request["memory"])
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
        for fd, path in ((1, request["stdout"]), (2, request["stderr"])):
            out = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
            os.dup2(out, fd)
            os.close(out)
        sys.stdout = open(1, "w", closefd=False)  # noqa: SIM115 - the process's own streams
        sys.stderr = open(2, "w", closefd=False)  # noqa: SIM115
        os.environ.update(request.get("env") or {})
        for key in request.get("unset") or ():
            os.environ.pop(key, None)
        from ddbsc.cli import main

        sys.argv = ["ddbsc", *request["argv"]]
        code = main(request["argv"])
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    except BaseException:
        traceback.print_exc()
        code = 1
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
            imported = {name.partition(".")[0] for name in set(sys.modules) - loaded}
            with open(request["imported"], "w") as fh:
                json.dump(sorted(imported), fh)
        finally:
            os._exit(code if isinstance(code, int) else 1)


def serve_one(request: dict) -> dict:
    start = time.monotonic()
    pid = os.fork()
    if pid == 0:
        child(request)
    deadline = start + float(request["timeout"])
    pending = request.get("signal")
    timed_out = False
    while True:
        done, status, usage = os.wait4(pid, os.WNOHANG)
        if done:
            break
        now = time.monotonic()
        if pending and os.path.exists(os.path.join(request["cwd"], pending[0])):
            os.kill(pid, pending[1])
            pending = None
        if now > deadline:
            timed_out = True
            os.kill(pid, signal.SIGKILL)
            _, status, usage = os.wait4(pid, 0)
            break
        time.sleep(0.002)
    return {
        "code": os.waitstatus_to_exitcode(status),
        "seconds": time.monotonic() - start,
        "maxrss_kb": usage.ru_maxrss,
        "timed_out": timed_out,
    }


def main() -> None:
    with contextlib.redirect_stdout(sys.stderr):  # stdout is for the answers
        warm_up(sys.argv[1])
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        print(json.dumps(serve_one(json.loads(line))), flush=True)


if __name__ == "__main__":
    main()
