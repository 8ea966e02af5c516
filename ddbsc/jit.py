"""``register_jitable``: code that runs as Python on numbers or arrays and compiles into
the numba kernels (a no-op decorator where numba is missing)."""

from __future__ import annotations

try:
    from numba.extending import register_jitable
except ImportError:  # pragma: no cover - numba is a core dependency

    def register_jitable(*args, **kwargs):
        return args[0] if args and callable(args[0]) else (lambda f: f)


__all__ = ["register_jitable"]
