"""``el-tensegrity cache``: show or clear the compiled-model cache."""

from __future__ import annotations

import sys

NAME = "cache"
HELP = "show the compiled-model cache (location, entries, size) or clear it (and the stored rest states)"


def add_arguments(ap) -> None:
    ap.add_argument("action", nargs="?", default="info", choices=["info", "clear"], help="default: info")


def _size(path) -> int:
    if not path.is_dir() or path.is_symlink():
        return path.lstat().st_size
    return sum(f.lstat().st_size for f in path.rglob("*") if not f.is_dir())


def _kind(name: str) -> str:
    """What a child of the cache root is (see docs/compiled.md, layout)."""
    for prefix, kind in (("tmp-", "build in progress"), ("lock-", "build lock"), ("trash-", "being removed"),
                         ("quarantine-", "quarantined (failed its probe)")):
        if name.startswith(prefix):
            return kind
    return "library"


def run(args) -> int:
    from ..codegen import CacheError, cache_root, clear_cache

    root = cache_root()  # the user cache directory / the current layout version
    if args.action == "clear":
        from ..scenarios import _rest_store

        try:
            n = clear_cache()
        except CacheError as exc:
            print(f"el-tensegrity cache: error: {exc}", file=sys.stderr)
            return 1
        print(f"removed {n} cache entr{'y' if n == 1 else 'ies'} from {root}")
        k = _rest_store.clear()
        if k:
            print(f"removed {k} stored rest state{'' if k == 1 else 's'} from {_rest_store.store_dir()}")
        return 0
    try:
        entries = sorted(root.iterdir()) if root.is_dir() else []
    except OSError as exc:
        print(f"el-tensegrity cache: error: cannot list {root}: {exc.strerror or exc}", file=sys.stderr)
        return 1
    print(f"compiled-model cache: {root} (override with $EL_TENSEGRITY_CACHE)")
    total, libraries = 0, 0
    for e in entries:
        try:
            s = _size(e)
        except OSError:
            s = 0
        total += s
        kind = _kind(e.name)
        libraries += kind == "library"
        print(f"  {e.name}  {s / 1e6:8.1f} MB" + ("" if kind == "library" else f"  ({kind})"))
    other = len(entries) - libraries
    print(f"  {len(entries)} entries{f' ({libraries} libraries, {other} other)' if other else ''}, "
          f"{total / 1e6:.1f} MB")
    return 0
