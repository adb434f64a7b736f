"""How good the long commands' time-left estimates were: reads a benchmark's OUT/progress.json
(``experiments.progress.Eta.record``) and prints, for the estimates made after the first tenth
of the items, the predicted end (elapsed + time left) against the actual end.

    python benchmarks/progress_check.py OUT/progress.json [--json]
"""

import json
import sys

import numpy as np


def check(record: dict) -> dict:
    total, items = record["total_s"], record["items"]
    after = [(e["elapsed_s"], e["left_s"]) for e in record["estimates"]
             if e["left_s"] is not None and e["done"] >= items / 10]
    err = np.array([(t + left) / total - 1 for t, left in after])
    return {"total_s": total, "items": items, "estimates_after_first_tenth": int(err.size),
            "median_end_error": float(np.median(err)), "max_abs_end_error": float(np.abs(err).max()),
            "share_within_30_percent": float(np.mean(np.abs(err) <= 0.3))}


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--json"]
    if len(args) != 1:
        raise SystemExit("usage: python benchmarks/progress_check.py OUT/progress.json [--json]")
    with open(args[0]) as f:
        result = check(json.load(f))
    print(json.dumps(result, indent=1) if "--json" in sys.argv else
          f"{result['items']} items in {result['total_s']:.0f} s; after the first tenth "
          f"({result['estimates_after_first_tenth']} estimates) the predicted end was off by "
          f"{result['median_end_error']:+.0%} (median), {result['max_abs_end_error']:.0%} at most, "
          f"within 30% in {result['share_within_30_percent']:.0%} of them")
