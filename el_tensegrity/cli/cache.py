"""``el-tensegrity cache``: show or clear the compiled-model cache."""

from __future__ import annotations

NAME = "cache"
HELP = "show the compiled-model cache (location, entries, size) or clear it"


def add_arguments(ap) -> None:
    ap.add_argument("action", nargs="?", default="info", choices=["info", "clear"], help="default: info")


def _size(path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


def run(args) -> int:
    from ..codegen import cache_root, clear_cache

    root = cache_root()  # the user cache directory / the current layout version
    if args.action == "clear":
        n = clear_cache()
        print(f"removed {n} cache entr{'y' if n == 1 else 'ies'} from {root}")
        return 0
    entries = sorted(p for p in root.iterdir()) if root.is_dir() else []
    print(f"compiled-model cache: {root} (override with $EL_TENSEGRITY_CACHE)")
    total = 0
    for e in entries:
        s = _size(e) if e.is_dir() else e.stat().st_size
        total += s
        print(f"  {e.name}  {s / 1e6:8.1f} MB")
    print(f"  {len(entries)} entries, {total / 1e6:.1f} MB")
    return 0
