"""``python -m rtiacq.bench STAGE [options]``: run one stage's benchmark."""

from __future__ import annotations

import importlib
import importlib.util
import sys

from rtiacq.bench import STAGES


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    available = [s for s, m in STAGES.items()
                 if importlib.util.find_spec(f"rtiacq.bench.{m}") is not None]
    if not argv or argv[0] in ("-h", "--help"):
        print("usage: python -m rtiacq.bench STAGE [options]\nstages: " + ", ".join(available))
        return 0 if argv else 2
    stage = argv[0]
    if stage not in available:
        print(f"rtiacq.bench: unknown stage {stage!r}; choose from {', '.join(available)}",
              file=sys.stderr)
        return 2
    mod = importlib.import_module(f"rtiacq.bench.{STAGES[stage]}")
    return int(mod.main(argv[1:]) or 0)


if __name__ == "__main__":
    sys.exit(main())
