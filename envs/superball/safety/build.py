"""Command line: build (or resume building) a safe-action set.

    python -m envs.superball.safety.build --size 100000 --seed 0 --out safe_set.npz [--robot normal]
        [--limit 250] [--batch-size 8192] [--max-candidates N] [--workers 2]

Without ``--out`` the set goes to the default cache (what ``load_default_projector`` uses).
Rerunning an interrupted command resumes it from ``<out>.partial``.
"""

from __future__ import annotations

import argparse
import sys

from envs.superball.params import ROBOTS
from envs.superball.safety.builder import DEFAULT_BATCH_SIZE, build_safe_set
from envs.superball.safety.defaults import DEFAULT_SEED, DEFAULT_SIZE, default_set_path
from envs.superball.safety.safe_set import SafeSetError, load_safe_set


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m envs.superball.safety.build",
                                     description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--size", type=int, default=DEFAULT_SIZE, help="safe settings wanted")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED)
    parser.add_argument("--out", default=None, help="output .npz (default: the cache)")
    parser.add_argument("--robot", choices=sorted(ROBOTS), default="normal")
    parser.add_argument("--limit", type=float, default=None,
                        help="tension limit in N (default: the robot's safe_tension_limit)")
    parser.add_argument("--batch-size", type=int, default=DEFAULT_BATCH_SIZE)
    parser.add_argument("--max-candidates", type=int, default=None)
    parser.add_argument("--workers", type=int, default=1, help="parallel processes")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    params = ROBOTS[args.robot]
    out = args.out or default_set_path(params, args.size, args.seed, args.limit)
    try:
        try:
            done = load_safe_set(out, params, args.limit)
            if len(done) == args.size and done.meta.get("seed") == args.seed:
                print(f"{out}: already complete ({len(done)} safe settings)")
                return 0
            raise SafeSetError(f"{out} holds a different set (size {len(done)}, seed "
                               f"{done.meta.get('seed')}); choose another --out")
        except FileNotFoundError:
            pass
        build_safe_set(params, args.size, tension_limit=args.limit, seed=args.seed,
                       batch_size=args.batch_size, max_candidates=args.max_candidates,
                       out=out, progress=not args.no_progress, log=print,
                       workers=args.workers)
    except SafeSetError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
