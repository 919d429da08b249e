#!/usr/bin/env python3
"""Prints what a ctest run ran: the time per label and the slowest tests.

    scripts/test_report.py JUNIT_XML TESTS_JSON [--slowest N]

JUNIT_XML is ctest's --output-junit file, TESTS_JSON the output of
`ctest --show-only=json-v1` (the tests' labels). A test carries every label
it has, so a label's time is the sum of its tests' times (tests run in
parallel: the sum can exceed the wall time).
"""
import argparse
import json
import sys
import xml.etree.ElementTree as ET


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("junit")
    ap.add_argument("tests_json")
    ap.add_argument("--slowest", type=int, default=10)
    a = ap.parse_args()
    try:
        cases = ET.parse(a.junit).getroot().iter("testcase")
        with open(a.tests_json) as f:
            listing = json.load(f)
    except (OSError, ET.ParseError, json.JSONDecodeError) as e:
        print(f"test_report: cannot read the results: {e}", file=sys.stderr)
        return 1
    labels = {}
    for t in listing.get("tests", []):
        for p in t.get("properties", []):
            if p.get("name") == "LABELS":
                labels[t["name"]] = p.get("value", [])
    ran = []
    for c in cases:
        status = c.get("status", "run")
        if status == "notrun" or c.find("skipped") is not None and status != "fail":
            status = "skipped" if c.find("skipped") is not None else status
        ran.append((c.get("name"), float(c.get("time", 0) or 0), status))
    by_label = {}
    for name, secs, status in ran:
        for lab in labels.get(name, ["(no label)"]) or ["(no label)"]:
            n, s, failed = by_label.get(lab, (0, 0.0, 0))
            by_label[lab] = (n + 1, s + secs, failed + (status == "fail"))
    print(f"\ntest_report: {len(ran)} tests, {sum(s for _, s, _ in ran):.1f} s of test time")
    print(f"{'label':<16} {'tests':>6} {'seconds':>9} {'failed':>7}")
    for lab, (n, s, failed) in sorted(by_label.items(), key=lambda kv: -kv[1][1]):
        print(f"{lab:<16} {n:>6} {s:>9.1f} {failed:>7}")
    print(f"slowest {min(a.slowest, len(ran))}:")
    for name, secs, status in sorted(ran, key=lambda r: -r[1])[: a.slowest]:
        print(f"  {secs:8.1f} s  {name}{'' if status in ('run', 'pass') else '  (' + status + ')'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
