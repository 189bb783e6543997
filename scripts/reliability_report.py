#!/usr/bin/env python3
"""Regenerates docs/reliability.md's tables from what the reliability scripts wrote.

Each table sits between the markers <!-- generated:NAME --> and <!-- end:NAME --> and
comes from one source; a source that is missing leaves its table as it was (and says
so). Run the scripts first:

  fuzz          scripts/fuzz.sh SECONDS: build/sanitize/fuzz-report-<SECONDS>s.md (the longest run there is)
  sanitizers    scripts/sanitize.sh (build/sanitize/ctest.log), SANITIZE=thread scripts/sanitize.sh
                (build/sanitize-thread/ctest.log), scripts/sanitize_python.sh (build/sanitize-python/pytest.xml)
  concurrency   the concurrent tests' lines of build/sanitize-thread/ctest.log
  crash         python bench/recording_crash_bench.py (bench/results/recording_crash.json)
  damaged       the damaged-input tests, listed from build/sanitize's GoogleTest binary and
                pytest's collection, and their results in the sanitizer runs
  soak          python bench/soak_bench.py (bench/results/soak.json)

    python scripts/reliability_report.py            # rewrite docs/reliability.md
    python scripts/reliability_report.py --check    # exit 1 if it would change
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Optional

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "reliability.md"

# what makes a test a concurrency test, and a damaged-input test, by its name
CONCURRENT = re.compile(r"Thread|Concurren|Parallel|Swap|Team|Readers|LiveModel|Pool", re.I)
DAMAGED = re.compile(r"truncat|corrupt|damag|torn|malform|hostile|garbage|flip|bad_|Bad[A-Z]|foreign|"
                     r"invalid|broken|cut|crc|checksum|nan_|refus|reject", re.I)


def ctest_summary(log: Path) -> Optional[dict]:
    if not log.exists():
        return None
    text = log.read_text(errors="replace")
    # "100% tests passed out of 283", "99% tests passed, 4 tests failed out of 283"
    m = re.search(r"(\d+)% tests passed(?:, (\d+) tests? failed)? out of (\d+)", text)
    t = re.search(r"Total Test time \(real\) = +([\d.]+) sec", text)
    if not m:
        return None
    tests = {}
    for line in text.splitlines():
        # "  3/279 Test   #3: Name .....   Passed    0.35 sec", "***Failed", "***Exception: SegFault",
        # "Subprocess aborted***Exception:", "***Timeout"
        r = re.match(r"\s*\d+/\d+ Test +#\d+: (\S+) \.*\s*(.*?)\s+([\d.]+) sec\s*$", line)
        if r:
            status = r.group(2).strip("* ")
            tests[r.group(1)] = ("Passed" if status == "Passed" else status or "?", float(r.group(3)))
    return {"total": int(m.group(3)), "failed": int(m.group(2) or 0), "seconds": float(t.group(1)) if t else None,
            "tests": tests, "date": _date(log)}


def junit_summary(path: Path) -> Optional[dict]:
    """pytest's JUnit XML at path, or summed over path's siblings pytest*.xml when the suite
    ran in parts (pytest-part1.xml, ...)."""
    paths = [path] if path.exists() else sorted(path.parent.glob("pytest*.xml"))
    if not paths:
        return None
    out = {"total": 0, "failed": 0, "skipped": 0, "seconds": 0.0, "date": _date(paths[-1])}
    for p in paths:
        root = ET.parse(p).getroot()
        suite = root if root.tag == "testsuite" else root.find("testsuite")
        a = suite.attrib
        out["total"] += int(a["tests"])
        out["failed"] += int(a["failures"]) + int(a["errors"])
        out["skipped"] += int(a["skipped"])
        out["seconds"] += float(a["time"])
    return out


def _date(path: Path) -> str:
    import datetime

    return datetime.datetime.fromtimestamp(path.stat().st_mtime).strftime("%Y-%m-%d")


def fuzz_table() -> Optional[str]:
    runs = sorted((ROOT / "build" / "sanitize").glob("fuzz-report-*s.md"),
                  key=lambda p: int(re.search(r"-(\d+)s\.md$", p.name).group(1)))
    if not runs:
        return None
    longest = runs[-1]
    seconds = int(re.search(r"-(\d+)s\.md$", longest.name).group(1))
    return (f"`scripts/fuzz.sh {seconds}` ({seconds / 60:g} minutes per target), {_date(longest)}, "
            f"starting from the seed corpora and what earlier runs kept:\n\n" + longest.read_text().strip())


def sanitizer_table() -> Optional[str]:
    rows = []
    for name, build, summary in (
            ("C++ suite (GoogleTest), `-fsanitize=address,undefined`", "scripts/sanitize.sh",
             ctest_summary(ROOT / "build" / "sanitize" / "ctest.log")),
            ("C++ suite (GoogleTest), `-fsanitize=thread`", "SANITIZE=thread scripts/sanitize.sh",
             ctest_summary(ROOT / "build" / "sanitize-thread" / "ctest.log")),
            ("Python suite (pytest), the extension under `-fsanitize=address,undefined` (the browser tests "
             "left out: chromium aborts with the ASan runtime preloaded)", "scripts/sanitize_python.sh",
             junit_summary(ROOT / "build" / "sanitize-python" / "pytest.xml"))):
        if summary is None:
            rows.append(f"| {name} | `{build}` | not run | | |")
            continue
        result = "all pass" if summary["failed"] == 0 else f"**{summary['failed']} fail**"
        skipped = f", {summary['skipped']} skipped" if summary.get("skipped") else ""
        seconds = f"{summary['seconds']:.0f} s" if summary["seconds"] is not None else "?"
        rows.append(f"| {name} | `{build}` | {summary['total']} tests{skipped}: {result} | {seconds} | {summary['date']} |")
    return "| suite | command | result | time | run |\n|---|---|---|---:|---|\n" + "\n".join(rows)


def concurrency_table() -> Optional[str]:
    summary = ctest_summary(ROOT / "build" / "sanitize-thread" / "ctest.log")
    if summary is None:
        return None
    rows = [f"| `{name}` | {status} | {seconds:.2f} s |" for name, (status, seconds) in sorted(summary["tests"].items())
            if CONCURRENT.search(name)]
    return (f"Under ThreadSanitizer ({summary['date']}), the tests that run threads against each other:\n\n"
            "| test | result | time |\n|---|---|---:|\n" + "\n".join(rows))


def crash_table() -> Optional[str]:
    path = ROOT / "bench" / "results" / "recording_crash.json"
    if not path.exists():
        return None
    r = json.loads(path.read_text())
    moments = ", ".join(f"{k} {v}" for k, v in sorted(r["by_moment"].items()))
    durabilities = ", ".join(f"{k} {v}" for k, v in sorted(r["by_durability"].items()))
    return ("| measure | result |\n|---|---|\n"
            f"| recorders killed with SIGKILL | {r['kills']} (seed {r['seed']}, {r['seconds']:.0f} s, {_date(path)}) |\n"
            f"| where the kill came | {moments} |\n"
            f"| durability policies | {durabilities} |\n"
            f"| acknowledged samples verified bit for bit after the kill | {r['acknowledged_checked']} |\n"
            f"| torn journal tails repaired | {r['torn_tails_repaired']} |\n"
            f"| orphan image files repaired | {r['orphans_repaired']} |\n"
            f"| acknowledged samples lost or damaged | **{r['failures']}** |")


def damaged_table() -> Optional[str]:
    binary = ROOT / "build" / "sanitize" / "tests" / "cpp" / "mlr_tests"
    if not binary.exists():
        return None
    listed = subprocess.run([str(binary), "--gtest_list_tests"], capture_output=True, text=True, check=True).stdout
    cpp: dict = {}
    suite = ""
    for line in listed.splitlines():
        if not line.startswith(" "):
            suite = line.strip().rstrip(".")
        elif DAMAGED.search(line):
            cpp.setdefault(suite, []).append(f"{suite}.{line.split('#')[0].strip()}")
    results = (ctest_summary(ROOT / "build" / "sanitize" / "ctest.log") or {"tests": {}})["tests"]
    collected = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider",
                                str(ROOT / "tests" / "python")], capture_output=True, text=True, cwd=ROOT).stdout
    python: dict = {}
    for line in collected.splitlines():
        if "::" in line and DAMAGED.search(line.split("::", 1)[1]):
            python.setdefault(Path(line.split("::")[0]).name, []).append(line)
    junits = sorted((ROOT / "build" / "sanitize-python").glob("pytest*.xml"))
    junit = junits[0] if junits else ROOT / "build" / "sanitize-python" / "pytest.xml"
    passed_py = set()  # a test counts only where an ASan run passed it (one added since counts as not run)
    for one in junits:
        for case in ET.parse(one).getroot().iter("testcase"):
            if all(case.find(k) is None for k in ("failure", "error", "skipped")):
                passed_py.add(case.attrib.get("name", ""))
    rows = []
    for suite, names in sorted(cpp.items()):
        passed = sum(results.get(n, ("?",))[0] == "Passed" for n in names)
        state = f"{passed}/{len(names)} pass under ASan + UBSan" if results else "not run under ASan"
        rows.append(f"| C++ `{suite}` | {len(names)} | {state} |")
    for file, names in sorted(python.items()):
        good = sum(n.split("::")[-1] in passed_py for n in names)
        state = "not run under ASan" if not junit.exists() else f"{good}/{len(names)} pass under ASan + UBSan" + (
            "" if good == len(names) else f" ({len(names) - good} skipped there or added since that run)")
        rows.append(f"| Python `{file}` | {len(names)} | {state} |")
    total = sum(map(len, cpp.values())) + sum(map(len, python.values()))
    return (f"{total} tests feed damaged, foreign or hostile input (found by their names: {DAMAGED.pattern!r}) "
            "and check the error and that nothing stored is lost:\n\n"
            "| where | tests | result |\n|---|---:|---|\n" + "\n".join(rows))


def soak_table() -> Optional[str]:
    path = ROOT / "bench" / "results" / "soak.json"
    if not path.exists():
        return None
    r = json.loads(path.read_text())
    machine = r.get("machine", {})
    return (f"`python bench/soak_bench.py` ({r['duration_s']:.0f} s, {_date(path)}, "
            f"{machine.get('cpu_model') or 'this machine'}):\n\n" + r["table"])


SOURCES = {"fuzz": fuzz_table, "sanitizers": sanitizer_table, "concurrency": concurrency_table,
           "crash": crash_table, "damaged": damaged_table, "soak": soak_table}


def render(text: str) -> str:
    for name, make in SOURCES.items():
        pattern = re.compile(rf"(<!-- generated:{name} -->\n)(.*?)(<!-- end:{name} -->)", re.S)
        if not pattern.search(text):
            print(f"reliability_report: no markers for {name} in {DOC.name}", file=sys.stderr)
            continue
        table = make()
        if table is None:
            print(f"reliability_report: nothing to make the {name} table from; left as it was", file=sys.stderr)
            continue
        text = pattern.sub(lambda m: m.group(1) + table.strip() + "\n" + m.group(3), text)
    return text


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if the document would change, write nothing")
    args = parser.parse_args()
    before = DOC.read_text()
    after = render(before)
    if args.check:
        return int(after != before)
    DOC.write_text(after)
    print(f"reliability_report: {'rewrote' if after != before else 'no change to'} {DOC.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
