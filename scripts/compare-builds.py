#!/usr/bin/env python3
"""Compare two bfa builds output for output on every bundled model (a refactor's proof).

    scripts/compare-builds.py OLD_BFA NEW_BFA [--out DIR] [--models GLOB ...]

For every model in models/ and validation/models/ it runs, with both binaries:
  inspect, plan (--out), validate (--report), record (--report --save), and once
  `check validation/ --keep-plans`; then compares exit codes, stdout and stderr, the plan
  files (timing figures and peak memory zeroed: they vary run to run), the report files
  byte for byte, the kept plans and reports of `check` byte for byte, and the recordings
  with `rerun rrd compare` (which ignores the log_time timeline and recording ids).
Text output is compared after masking durations ("0.12 s", "15 ms") and memory peaks.
`--ignore-figure NAME` (repeatable) also zeroes the plan figure NAME, in the plan files and
in the plans `check` keeps: for a change that does the same work a shorter way and says so in
a counter (`exact_clearance_queries` when the clearance tables skip queries).
Exit 0 when everything matches, 1 with a list of differences otherwise.
"""

import argparse
import glob
import json
import os
import re
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RERUN = os.environ.get("RERUN") or os.path.join(ROOT, ".rerun-venv", "bin", "rerun")

TIME = re.compile(r"\b\d+(\.\d+)?(e-?\d+)?\s?(s|ms|µs|us)\b")
MEM = re.compile(r"\b\d+(\.\d+)?\s?(B|KiB|MiB|GiB|kB|MB|GB)\b")
RATE = re.compile(r"\b\d+(\.\d+)?\s?(checks/s|steps/s)")
# the seconds column of `bfa check`'s summary table, just before the result
SECS = re.compile(r"\s\d+\.\d+(\s+(ok|FAIL|BROKEN|broken|failed)\s*)$", re.M)


def mask(text):
    text = TIME.sub("<t>", text)
    text = MEM.sub("<mem>", text)
    text = SECS.sub(r" <t>\1", text)
    return RATE.sub("<rate>", text)


IGNORED = set()


def zero_timings(v):
    if isinstance(v, dict):
        out = {}
        for k, x in v.items():
            if k.endswith("seconds") or k == "peak_rss_bytes" or k in IGNORED:
                out[k] = None
            else:
                out[k] = zero_timings(x)
        return out
    if isinstance(v, list):
        return [zero_timings(x) for x in v]
    return v


def kept(path):
    """A file `check` kept: its bytes, or a plan with the ignored figures zeroed."""
    data = open(path, "rb").read()
    if IGNORED and path.endswith(".json"):
        try:
            return zero_ignored(json.loads(data))
        except ValueError:
            pass
    return data


def zero_ignored(v):
    if isinstance(v, dict):
        return {k: (None if k in IGNORED else zero_ignored(x)) for k, x in v.items()}
    if isinstance(v, list):
        return [zero_ignored(x) for x in v]
    return v


def run(cmd, folder=None):
    """Exit code, stdout and stderr (masked; the output folder named `<out>`)."""
    p = subprocess.run(cmd, capture_output=True, text=True)
    out, err = p.stdout, p.stderr
    if folder:
        out, err = out.replace(folder, "<out>"), err.replace(folder, "<out>")
    return p.returncode, mask(out), mask(err)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--out", help="keep outputs here (default: a temporary folder)")
    ap.add_argument("--models", nargs="*", help="model files (default: every bundled model)")
    ap.add_argument("--no-check", action="store_true", help="skip `bfa check validation/`")
    ap.add_argument("--ignore-figure", action="append", default=[], metavar="NAME",
                    help="also zero this plan figure (repeatable)")
    a = ap.parse_args()
    IGNORED.update(a.ignore_figure)
    models = a.models or sorted(
        glob.glob(os.path.join(ROOT, "models", "*.xml"))
        + glob.glob(os.path.join(ROOT, "validation", "models", "*.xml"))
    )
    out = a.out or tempfile.mkdtemp(prefix="bfa-compare-")
    diffs = []

    def same(what, x, y):
        if x != y:
            diffs.append(what)
            print(f"  DIFF {what}", flush=True)

    for m in models:
        name = os.path.splitext(os.path.basename(m))[0]
        print(f"{name}", flush=True)
        res = {}
        for tag, exe in (("old", a.old), ("new", a.new)):
            d = os.path.join(out, tag)
            os.makedirs(d, exist_ok=True)
            plan = os.path.join(d, f"{name}.plan.json")
            rep = os.path.join(d, f"{name}.report.json")
            rrd = os.path.join(d, f"{name}.rrd")
            r = {"inspect": run([exe, "inspect", m]), "plan": run([exe, "plan", m, "--out", plan], d)}
            r["plan_file"] = zero_timings(json.load(open(plan))) if os.path.exists(plan) else None
            if os.path.exists(plan):
                r["validate"] = run([exe, "validate", m, plan, "--report", rep], d)
                r["report"] = open(rep, "rb").read() if os.path.exists(rep) else None
                args = [exe, "record", m, plan, "--save", rrd]
                if os.path.exists(rep):
                    args[4:4] = ["--report", rep]
                r["record"] = run(args, d)
            res[tag] = (r, rrd)
        (o, orrd), (n, nrrd) = res["old"], res["new"]
        for k in sorted(set(o) | set(n)):
            same(f"{name}: {k}", o.get(k), n.get(k))
        if os.path.exists(orrd) or os.path.exists(nrrd):
            if not (os.path.exists(orrd) and os.path.exists(nrrd)):
                same(f"{name}: recording exists", os.path.exists(orrd), os.path.exists(nrrd))
            else:
                c = subprocess.run([RERUN, "rrd", "compare", orrd, nrrd], capture_output=True, text=True)
                if c.returncode != 0:
                    same(f"{name}: recording (rerun rrd compare: {c.stderr.strip()[:300]})", 0, 1)

    if not a.no_check:
        print("check validation/", flush=True)
        runs = {}
        for tag, exe in (("old", a.old), ("new", a.new)):
            kd = os.path.join(out, tag, "check")
            rc, so, se = run([exe, "check", os.path.join(ROOT, "validation"), "--keep-plans", kd,
                              "--record-failures", os.path.join(out, tag, "failures")], os.path.join(out, tag))
            files = {}
            for f in sorted(glob.glob(os.path.join(kd, "*"))):
                files[os.path.basename(f)] = kept(f)
            runs[tag] = (rc, so, se, files)
        same("check: exit code", runs["old"][0], runs["new"][0])
        same("check: stdout", runs["old"][1], runs["new"][1])
        same("check: stderr", runs["old"][2], runs["new"][2])
        of, nf = runs["old"][3], runs["new"][3]
        same("check: kept file names", sorted(of), sorted(nf))
        for k in sorted(set(of) & set(nf)):
            same(f"check: {k}", of[k], nf[k])

    print(f"{len(models)} models; outputs in {out}")
    if diffs:
        print(f"{len(diffs)} differences:")
        for d in diffs:
            print(f"  {d}")
        return 1
    print("no differences")
    return 0


if __name__ == "__main__":
    sys.exit(main())
