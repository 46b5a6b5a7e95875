#!/usr/bin/env python3
"""real_motion.sh's table rows: a session's registration (register-eval's per-frame CSV and
register's report) and its held-out take posed from markers (evaluate's labels.csv and
regions.csv), against the targets of issue 28.
usage: real_motion_table.py KIND REGISTER_EVAL_LOG REGISTER_EVAL_CSV REPORT_CSV EVAL_DIR HELD"""
import csv
import re
import sys
from collections import defaultdict


def rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def main():
    kind, reg_log, reg_csv, report_csv, eval_dir, held = sys.argv[1:7]
    log = open(reg_log).read()
    covered, p95 = map(float, re.search(r"covered by the scan.*: mean ([0-9.]+) mm, p95 ([0-9.]+) mm", log).groups())
    every = float(re.search(r"all base vertices: mean ([0-9.]+) mm", log).group(1))
    frames = rows(reg_csv)
    report = rows(report_csv)
    refused = sum(1 for r in report if r.get("status") == "failed")
    flagged = sum(1 for r in report if r.get("flags"))
    by_label = defaultdict(list)
    for r in frames:
        by_label[r["label"]].append(float(r["all_mean_mm"]))
    worst = max(by_label.items(), key=lambda kv: sum(kv[1]) / len(kv[1]))
    n = len(frames)
    print(f"| {kind} | registration, {n} frames | covered {covered:.3f}, p95 {p95:.3f}, every vertex {every:.3f}; "
          f"worst label {worst[0]} {sum(worst[1]) / len(worst[1]):.3f} ({len(worst[1])} frames); "
          f"{refused} refused, {flagged} flagged |")
    overall = [r for r in rows(f"{eval_dir}/labels.csv") if r["label"] == "(all)"][0]
    regions = rows(f"{eval_dir}/regions.csv")
    worse = [r["region"] for r in regions if float(r["model_truth_mean_mm"]) > float(r["no_motion_truth_mean_mm"])]
    thirds = {r["region"]: r for r in regions if r["region"].endswith("third")}
    cells = "; ".join(
        f"{name.split()[0]} {float(r['model_truth_mean_mm']):.3f} (no motion {float(r['no_motion_truth_mean_mm']):.3f}, "
        f"registration {float(r['registration_truth_mean_mm']):.3f})" for name, r in thirds.items())
    bottom = thirds["bottom third"]
    ratio = float(bottom["model_truth_mean_mm"]) / float(bottom["registration_truth_mean_mm"])
    print(f"| {kind} | held-out {held}, {overall['frames']} frames, posed from markers | mean {float(overall['model_truth_mean_mm']):.3f}, "
          f"p95 {float(overall['model_truth_p95_mm']):.3f} (no motion {float(overall['no_motion_truth_mean_mm']):.3f}); {cells}; "
          f"bottom third / registration {ratio:.2f}; worse than no motion: {', '.join(worse) if worse else 'none'} |")


if __name__ == "__main__":
    main()
