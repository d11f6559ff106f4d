#!/usr/bin/env python3
"""Fails when a test that must run did not: every ctest entry that skipped (or was disabled) but
is not labelled "hardware". Run by ./dev.sh test after each ctest run (Release and sanitizers).

usage: check_skips.py BUILD_DIR JUNIT_FILE
  BUILD_DIR   the ctest build folder (its test labels come from `ctest --show-only=json-v1`)
  JUNIT_FILE  the report of the run, written by `ctest --output-junit JUNIT_FILE`

ctest reports "Skipped" whenever a case's output holds gtest's "[  SKIPPED ]", whatever its exit
code: a skipped case whose output also shows a failure (a sanitizer report at exit, a crash before
gtest's summary) fails here even when labelled "hardware".

Also fails when an entry carries no label at all (every raycal test has its module's label; one
without was missed by the registration in cmake/raycal.cmake) or when the report is missing.
"""
import json
import re
import subprocess
import sys
import xml.etree.ElementTree as ElementTree

ALLOWED_TO_SKIP = "hardware"


def labels_of_tests(build_dir):
    listing = subprocess.run(["ctest", "--test-dir", build_dir, "--show-only=json-v1"],
                             check=True, capture_output=True, text=True).stdout
    labels = {}
    for test in json.loads(listing)["tests"]:
        values = []
        for prop in test.get("properties", []):
            if prop["name"] == "LABELS":
                values = prop["value"]
        labels[test["name"]] = values
    return labels


def skip_reason(testcase):
    """gtest's message after "Skipped" (GTEST_SKIP() << ...), else what ctest says."""
    output = testcase.findtext("system-out") or ""
    match = re.search(r": Skipped\n(.*?)\n*\[  SKIPPED \]", output, re.S)
    if match and match.group(1).strip():
        return " / ".join(line.strip() for line in match.group(1).strip().splitlines())
    skipped = testcase.find("skipped")
    if skipped is not None and skipped.get("message"):
        return skipped.get("message")
    return testcase.get("status", "not run")


# What a case that really skipped and then exited cleanly cannot print.
FAILURE_MARKERS = re.compile(r"\[  FAILED  \]|ERROR: (Address|Leak|Thread|Memory)Sanitizer|runtime error:")


def failed_after_skip(testcase):
    """Why the skipped case's output shows a failure, or None."""
    output = testcase.findtext("system-out") or ""
    marker = FAILURE_MARKERS.search(output)
    if marker:
        return f"its output also shows a failure ({marker.group(0).strip()})"
    if "[  SKIPPED ] 1 test, listed below" not in output:
        return ("its output ends before gtest's summary (a crash or an abort, or ctest cut the output: "
                "see --test-output-size-failed in dev.sh)")
    return None


def main(argv):
    if len(argv) != 3:
        sys.stderr.write(__doc__)
        return 2
    build_dir, junit = argv[1], argv[2]
    try:
        cases = ElementTree.parse(junit).getroot().iter("testcase")
    except (OSError, ElementTree.ParseError) as error:
        print(f"check_skips: cannot read the ctest report {junit}: {error}", file=sys.stderr)
        return 1
    labels = labels_of_tests(build_dir)
    unlabelled = sorted(name for name, values in labels.items() if not values)
    problems = [f"  {name}: has no label (not registered by raycal_add_test's properties)"
                for name in unlabelled]
    total = skipped_allowed = 0
    for testcase in cases:
        name = testcase.get("name")
        status = testcase.get("status")
        total += 1
        if status not in ("notrun", "disabled"):
            continue
        failure = failed_after_skip(testcase) if status == "notrun" else None
        if failure:
            problems.append(f"  {name}: reported skipped, but {failure}")
            continue
        if ALLOWED_TO_SKIP in labels.get(name, []):
            skipped_allowed += 1
            print(f"check_skips: {name} skipped (labelled {ALLOWED_TO_SKIP}): {skip_reason(testcase)}")
            continue
        problems.append(f"  {name}: {skip_reason(testcase)}")
    if total == 0:
        problems.append(f"  the report {junit} lists no test")
    if problems:
        print(f"check_skips: {len(problems)} problem(s) in {build_dir}: only tests labelled "
              f"\"{ALLOWED_TO_SKIP}\" may skip, and only cleanly:", file=sys.stderr)
        print("\n".join(problems), file=sys.stderr)
        return 1
    print(f"check_skips: {build_dir}: {total} tests, none skipped but {skipped_allowed} labelled "
          f"{ALLOWED_TO_SKIP}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
