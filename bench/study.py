"""Study demo speed: scripted participants through the behaviour core, then the analysis.

    python bench/study.py [--participants 4] [--repeats 3]

Prints the median seconds of `run_study` (every session through the controller and engine,
logs, scripts, answers) and of `analyse` (tables and statistics), per run and per input event.
Target: 4 participants well under 3 minutes on the 2-core machine.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from services.study.analyse import analyse  # noqa: E402
from services.study.demo import run_study  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--participants", type=int, default=4)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args(argv)
    study_s, analyse_s, inputs = [], [], 0
    for _ in range(args.repeats):
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "study"
            summary = run_study(out, args.participants, args.seed)
            inputs = summary["inputs"]
            study_s.append(summary["seconds"])
            t = time.perf_counter()
            analyse(out)
            analyse_s.append(time.perf_counter() - t)
    s, a = statistics.median(study_s), statistics.median(analyse_s)
    print(
        f"{args.participants} participants, {inputs} inputs, median of {args.repeats}: "
        f"study {s:.2f} s ({1e3 * s / inputs:.2f} ms per input), analyse {a:.2f} s, "
        f"together {s + a:.2f} s = {100 * (s + a) / 180:.1f} % of the 3-minute target"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
