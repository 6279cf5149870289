#!/usr/bin/env python3
"""Summarises a `reefmesh study` results.csv into the tables of docs/study.md.

Sums over the pairs that have ground truth (or over --pairs NAME,NAME): matches per stage, the
mean of the per-pair percent gains over `none` (Table 2's average row), the wrong share
(points > 5 % off) per stage, correct points (<= 5 %) and the mean of the per-pair median depth
errors after the filters.

Usage: benchmarks/study_summary.py results.csv [--pairs a,b,c] [--counts-only]
"""
import argparse
import csv
import collections
import statistics


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results")
    ap.add_argument("--pairs", help="comma-separated pair names (default: pairs with truth)")
    ap.add_argument("--counts-only", action="store_true",
                    help="per pair: left keypoints / matched / rule / filters")
    args = ap.parse_args()
    rows = [r for r in csv.DictReader(open(args.results)) if r["status"] == "ok"]
    cell = {(r["pair"], r["enhancement"], r["features"], r["stage"]): r for r in rows}
    features = list(dict.fromkeys(r["features"] for r in rows))
    enhancements = list(dict.fromkeys(r["enhancement"] for r in rows))
    if args.pairs:
        pairs = args.pairs.split(",")
    else:
        pairs = list(dict.fromkeys(r["pair"] for r in rows if r["compared"]))
        if not pairs:
            pairs = list(dict.fromkeys(r["pair"] for r in rows))

    if args.counts_only:
        for p in pairs:
            print(f"\n{p}: left keypoints / matched / rule / filters")
            print("| enhancement | " + " | ".join(features) + " |")
            print("|---|" + "---:|" * len(features))
            for e in enhancements:
                out = []
                for f in features:
                    m = [cell.get((p, e, f, s)) for s in ("matched", "outlier_rule", "filters")]
                    if None in m:
                        out.append("-")
                        continue
                    out.append(f"{m[0]['keypoints_left']} / " +
                               " / ".join(x["matches"] for x in m))
                print(f"| {e} | " + " | ".join(out) + " |")
        return

    def num(r, k):
        return float(r[k]) if r and r[k] != "" else 0.0

    print("| features | enhancement | matched | after rule | after filters | gain over none "
          "(before / after rule) | wrong % matched | wrong % after rule | wrong % after filters "
          "| correct (<= 5%) after filters | median err % after filters |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for f in features:
        for e in enhancements:
            sums = collections.defaultdict(float)
            gains = {"matched": [], "outlier_rule": []}
            medians = []
            for p in pairs:
                for s in ("matched", "outlier_rule", "filters"):
                    r = cell.get((p, e, f, s))
                    sums[s] += num(r, "matches")
                    compared = num(r, "compared")
                    sums[s + "_compared"] += compared
                    sums[s + "_wrong"] += num(r, "wrong_pct") * compared / 100
                    if s == "filters":
                        sums["correct"] += num(r, "within_5pct") * compared / 100
                        if r and r["median_depth_error_pct"] != "":
                            medians.append(float(r["median_depth_error_pct"]))
                    if s in gains and e != "none":
                        base = num(cell.get((p, "none", f, s)), "matches")
                        if base > 0:
                            gains[s].append(100 * (num(r, "matches") / base - 1))

            def wrong(s):
                c = sums[s + "_compared"]
                return f"{100 * sums[s + '_wrong'] / c:.1f}" if c else "-"

            gain = "-" if e == "none" else (
                f"{statistics.mean(gains['matched']):+.1f}% / "
                f"{statistics.mean(gains['outlier_rule']):+.1f}%" if gains["matched"] else "-")
            med = f"{statistics.mean(medians):.2f}" if medians else "-"
            print(f"| {f} | {e} | {sums['matched']:.0f} | {sums['outlier_rule']:.0f} | "
                  f"{sums['filters']:.0f} | {gain} | {wrong('matched')} | "
                  f"{wrong('outlier_rule')} | {wrong('filters')} | {sums['correct']:.0f} | {med} |")


if __name__ == "__main__":
    main()
