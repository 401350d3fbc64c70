"""Sum JUnit XML results (pytest and rostest alike) and fail on failures or on no tests.

Prints each failed case with the end of its message (so a CI log says why, not only where),
then the closing line ``N passed, N failed, N skipped``; exits 1 if anything failed or errored,
or if no test ran at all.
"""
import glob
import os
import sys
import xml.etree.ElementTree as ET

MESSAGE_LINES = 25  # lines of a failure's message printed: its first 5 and its last 20


def failure_text(case):
    """The failed case's name, then the start (rosunit puts the assertion there) and the end
    (pytest's traceback ends with it) of its failure or error."""
    bad = case.find("failure")
    if bad is None:
        bad = case.find("error")
    text = "\n".join(t for t in (bad.get("message"), bad.text) if t and t.strip())
    lines = text.strip().splitlines()
    if len(lines) > MESSAGE_LINES:
        lines = lines[:5] + ["..."] + lines[5 - MESSAGE_LINES:]
    name = "%s.%s" % (case.get("classname", "?"), case.get("name", "?"))
    return "\n".join(["--- %s" % name] + ["    " + line for line in lines])


def count(path, out=print):
    root = ET.parse(path).getroot()
    suites = [root] if root.tag == "testsuite" else root.findall("testsuite")
    total = failed = skipped = 0
    for s in suites:
        cases = s.findall("testcase")
        if cases:
            for c in cases:
                total += 1
                if c.find("failure") is not None or c.find("error") is not None:
                    failed += 1
                    out(failure_text(c))
                elif c.find("skipped") is not None:
                    skipped += 1
        else:  # a suite with no cases but a failure count (rostest crashed before running)
            total += int(s.get("tests", 0))
            failed += int(s.get("failures", 0)) + int(s.get("errors", 0))
    return total, failed, skipped


def main(dirs):
    total = failed = skipped = 0
    files = sorted(f for d in dirs for f in glob.glob(os.path.join(d, "**", "*.xml"), recursive=True))
    for f in files:
        try:
            t, fl, sk = count(f)
        except ET.ParseError as exc:
            print("unreadable result file %s: %s" % (f, exc))
            t, fl, sk = 1, 1, 0
        if fl:
            print("FAILED in %s (above: why)" % f)
        total, failed, skipped = total + t, failed + fl, skipped + sk
    passed = total - failed - skipped
    print("%d passed, %d failed, %d skipped" % (passed, failed, skipped))
    if total == 0:
        print("no test ran: that is a failure")
        return 1
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
