"""``python -m bench [GROUP] [ARGS...]``: run one benchmark group (default: planners).

    python -m bench [planners] [--quick] [--repeat N] [--only NAME[,NAME]] [--json OUT]
                               [--markdown OUT]
    python -m bench e2e [same flags] [--no-zenoh] [--no-cli]
    python -m bench http [--quick] [--json OUT]
    python -m bench zenoh [--quick] [--json OUT] [--no-http]
    python -m bench render [--repeat N]
    python -m bench startup [--repeat N] [--size N]
    python -m bench potential [--repeat N] [--max-iterations K]
    python -m bench step [--quick] [--json OUT] [--no-load]
    python -m bench stream [--quick] [--json OUT] [--robots N] [--processes P] [--path-m M]
                           [--plan-nice N] [--no-streams]
    python -m bench http-stream [--streams N] [--rate HZ] [--seconds S] [--processes P]
                                [--json OUT]

Run from the repository root with the service on the path, e.g.
``PYTHONPATH=service:clients:. python -m bench``. Each group is ``main(argv)`` of its
module; see bench/README.md.
"""

from __future__ import annotations

import importlib
import sys

GROUPS = {
    "planners": "bench.planner_bench",
    "e2e": "bench.e2e_bench",
    "http": "bench.http_bench",
    "zenoh": "bench.zenoh_bench",
    "render": "bench.render_bench",
    "startup": "bench.startup_bench",
    "potential": "bench.potential_bench",
    "step": "bench.step_bench",
    "stream": "bench.stream_bench",
    "http-stream": "bench.http_stream_bench",
}
DEFAULT = "planners"


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    name = argv.pop(0) if argv and argv[0] in GROUPS else DEFAULT
    module = importlib.import_module(GROUPS[name])
    return int(module.main(argv) or 0)


if __name__ == "__main__":
    sys.exit(main())
