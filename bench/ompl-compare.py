#!/usr/bin/env python3
"""Compare bfa with OMPL 1.5 on the paper's Fig. 6 corridor (issue 21).

Reads the fig6 geometry from models/fig6_corridor_18arms_*.xml, builds bench/ompl/fig6_ompl.cpp
against Debian's libompl-dev (installing it when missing and we are root), checks the validity
test on known states, then for every gap times `bfa plan` as a fresh process (median of --runs)
and each OMPL planner over --seeds seeds with a --timeout, and prints a markdown table. See
bench/README.md for what is and is not the same test. Standard library only.

    python3 bench/ompl-compare.py [--gaps 15,20,25,40,60,nopath] [--planners RRTConnect,KPIECE1,BKPIECE1]
                                  [--seeds 3] [--timeout 30] [--runs 5] [--bfa PATH] [--json FILE]
"""

import argparse
import hashlib
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
SOURCE = os.path.join(HERE, "ompl", "fig6_ompl.cpp")
BUILD = os.path.join(HERE, ".build")
OMPL_INCLUDE = "/usr/include/ompl-1.5"
CXXFLAGS = ["-std=c++17", "-Wall", "-Wextra", "-O2", "-I" + OMPL_INCLUDE, "-I/usr/include/eigen3"]
LIBS = ["-lompl"]
ALL_GAPS = ["15", "20", "25", "40", "60", "nopath"]


def log(msg):
    print(msg, file=sys.stderr, flush=True)


def die(msg, code=2):
    log("ompl-compare: " + msg)
    sys.exit(code)


# ------------------------------------------------------------------ set-up


def ensure_ompl():
    """libompl-dev and g++ present, else installed (as root) or exit 2 saying what to install."""
    have = os.path.isdir(OMPL_INCLUDE) and shutil.which("g++")
    if have:
        return
    pkgs = ["libompl-dev", "g++"]
    if os.geteuid() != 0:
        die("needs Debian's libompl-dev (OMPL 1.5) and g++: run `sudo apt-get install -y libompl-dev g++`")
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    log("installing " + " ".join(pkgs) + " (apt-get)")
    cmd = ["apt-get", "install", "-y", "--no-install-recommends"] + pkgs
    if subprocess.run(cmd, env=env).returncode != 0:
        subprocess.run(["apt-get", "update"], env=env)
        if subprocess.run(cmd, env=env).returncode != 0:
            die("apt-get could not install " + " ".join(pkgs))
    if not os.path.isdir(OMPL_INCLUDE):
        die("libompl-dev is installed but %s is missing (not OMPL 1.5?)" % OMPL_INCLUDE)


def build():
    """Compile fig6_ompl into bench/.build/ unless the same source and flags were built already."""
    os.makedirs(BUILD, exist_ok=True)
    exe = os.path.join(BUILD, "fig6_ompl")
    stamp = exe + ".stamp"
    with open(SOURCE, "rb") as f:
        key = hashlib.sha256(f.read() + " ".join(CXXFLAGS + LIBS).encode()).hexdigest()
    if os.path.exists(exe) and os.path.exists(stamp) and open(stamp).read().strip() == key:
        return exe
    cmd = ["g++"] + CXXFLAGS + ["-o", exe, SOURCE] + LIBS
    log("building " + os.path.relpath(exe, REPO) + ": " + " ".join(cmd))
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        die("compiling fig6_ompl failed:\n" + r.stderr)
    if r.stderr.strip():
        log(r.stderr)  # warnings, if a compiler has any
    with open(stamp, "w") as f:
        f.write(key + "\n")
    return exe


def find_bfa(path):
    cands = [path] if path else []
    if not path:
        if os.environ.get("CARGO_TARGET_DIR"):
            cands.append(os.path.join(os.environ["CARGO_TARGET_DIR"], "release", "bfa"))
        cands.append(os.path.join(REPO, "target", "release", "bfa"))
        cands.append(os.path.expanduser("~/.cache/bfa-target/release/bfa"))
    for c in cands:
        if os.path.isfile(c) and os.access(c, os.X_OK):
            return os.path.abspath(c)
    die("no bfa binary (tried %s): build it with `cargo build --release` or pass --bfa PATH" % ", ".join(cands))


def bfa_env():
    env = dict(os.environ)
    lib = os.path.join(REPO, ".mujoco", "lib")
    if os.path.isdir(lib):  # the binary has an rpath; this only helps a copy moved elsewhere
        env["LD_LIBRARY_PATH"] = lib + (":" + env["LD_LIBRARY_PATH"] if env.get("LD_LIBRARY_PATH") else "")
    return env


# ------------------------------------------------------------------ the model


def floats(s, n=None, what=""):
    v = [float(x) for x in s.split()]
    if n is not None and len(v) != n:
        raise ValueError("%s: expected %d numbers, got %r" % (what, n, s))
    return v


ROTATIONS = ("quat", "euler", "axisangle", "xyaxes", "zaxis")


def read_model(path):
    """The planar chain, boxes, keyframes and bfa settings of a fig6 model (refuses what it cannot read)."""
    root = ET.parse(path).getroot()
    comp = root.find("compiler")
    if comp is not None and comp.get("angle", "degree") != "radian":
        raise ValueError("%s: only <compiler angle=\"radian\"> models are read" % path)
    custom = {}
    for num in root.iter("numeric"):
        custom[num.get("name")] = floats(num.get("data"))
    cell = custom.get("bfa_cell", [0.05])[0]
    bounds = custom.get("bfa_bounds")
    world = root.find("worldbody")
    boxes, bodies = [], []
    for g in world.findall("geom"):
        if g.get("type") != "box" or any(g.get(r) for r in ROTATIONS):
            raise ValueError("%s: obstacle %s is not an axis-aligned box" % (path, g.get("name")))
        c = floats(g.get("pos", "0 0 0"), 3, "pos")
        h = floats(g.get("size"), 3, "size")
        if abs(c[2]) > h[2]:
            raise ValueError("%s: box %s does not cross the plane z=0" % (path, g.get("name")))
        boxes.append({"name": g.get("name"), "centre": c[:2], "half": h[:2]})
    chain = world.findall("body")
    if len(chain) != 1:
        raise ValueError("%s: expected one serial chain under <worldbody>" % path)
    body, links = chain[0], []
    while body is not None:
        if any(body.get(r) for r in ROTATIONS):
            raise ValueError("%s: body %s is rotated; only offsets are read" % (path, body.get("name")))
        pos = floats(body.get("pos", "0 0 0"), 3, "pos")
        joints = body.findall("joint")
        if len(joints) != 1 or joints[0].get("type", "hinge") != "hinge":
            raise ValueError("%s: body %s needs exactly one hinge" % (path, body.get("name")))
        j = joints[0]
        if floats(j.get("axis", "0 0 1"), 3) != [0.0, 0.0, 1.0] or any(floats(j.get("pos", "0 0 0"), 3)):
            raise ValueError("%s: hinge %s is not about z at the body origin" % (path, j.get("name")))
        if j.get("limited") == "true" or j.get("range"):
            raise ValueError("%s: hinge %s has a range; this benchmark is for unlimited hinges" % (path, j.get("name")))
        caps = [g for g in body.findall("geom") if g.get("type") == "capsule"]
        if len(caps) != 1 or not caps[0].get("fromto"):
            raise ValueError("%s: body %s needs one capsule geom given by fromto" % (path, body.get("name")))
        ft = floats(caps[0].get("fromto"), 6, "fromto")
        if pos[2] or ft[2] or ft[5]:
            raise ValueError("%s: body %s leaves the plane z=0" % (path, body.get("name")))
        links.append({
            "body": body.get("name"), "joint": j.get("name"), "offset": pos[:2],
            "a": ft[0:2], "b": ft[3:5], "radius": floats(caps[0].get("size"))[0],
        })
        kids = body.findall("body")
        if len(kids) > 1:
            raise ValueError("%s: body %s branches; only a serial chain is read" % (path, body.get("name")))
        body = kids[0] if kids else None
    keys = {k.get("name"): floats(k.get("qpos"), len(links), "keyframe " + k.get("name")) for k in root.iter("key")}
    if "start" not in keys or "goal" not in keys:
        raise ValueError("%s: needs keyframes 'start' and 'goal'" % path)
    return {
        "path": path, "name": root.get("model"), "cell": cell, "bounds": bounds, "links": links,
        "boxes": boxes, "start": keys["start"], "goal": keys["goal"],
    }


def default_margin(cell, dim=2):
    """bfa's default safety margin: cell * (sqrt(D)/2 + 0.3)."""
    return cell * (math.sqrt(dim) / 2 + 0.3)


def write_scene(model, path, margin, arm_margin, self_collision, bounds=True, start=None, goal=None):
    fmt = lambda v: " ".join("%.12g" % x for x in v)
    lines = ["# %s (%s), written by bench/ompl-compare.py" % (model["name"], os.path.relpath(model["path"], REPO)),
             "links %d" % len(model["links"])]
    for l in model["links"]:
        lines.append("link %s %s %s %.12g   # %s" % (fmt(l["offset"]), fmt(l["a"]), fmt(l["b"]), l["radius"], l["body"]))
    lines.append("boxes %d" % len(model["boxes"]))
    for b in model["boxes"]:
        lines.append("box %s %s %s" % (fmt(b["centre"]), fmt(b["half"]), b["name"]))
    lines.append("bounds " + (fmt(model["bounds"]) if bounds and model["bounds"] else "none"))
    lines.append("margin %.12g" % margin)
    lines.append("arm_margin %.12g" % arm_margin)
    lines.append("self_collision %d" % (1 if self_collision else 0))
    lines.append("start " + fmt(start or model["start"]))
    lines.append("goal " + fmt(goal or model["goal"]))
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


def check_states(exe, scene, states, motion=False, resolution=None):
    with tempfile.NamedTemporaryFile("w", suffix=".states", delete=False) as f:
        for q in states:
            f.write(" ".join("%.17g" % x for x in q) + "\n")
        name = f.name
    try:
        cmd = [exe, "check", scene, name] + (["--motion"] if motion else [])
        if resolution:
            cmd += ["--resolution", "%.12g" % resolution]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            die("fig6_ompl check failed: " + r.stderr)
        return [json.loads(l) for l in r.stdout.splitlines() if l.strip()]
    finally:
        os.unlink(name)


# ------------------------------------------------------------------ runs


def run_bfa(bfa, model_path, runs, threads, workdir, extra):
    out = os.path.join(workdir, "plan.json")
    res = []
    for i in range(runs):
        cmd = [bfa, "plan", model_path, "--out", out, "--quiet"] + extra
        if threads:
            cmd += ["--threads", str(threads)]
        if os.path.exists(out):
            os.unlink(out)
        t0 = time.perf_counter()
        r = subprocess.run(cmd, capture_output=True, text=True, env=bfa_env())
        wall = time.perf_counter() - t0
        if r.returncode not in (0, 3, 4) or not os.path.exists(out):
            die("bfa plan %s failed (exit %d): %s" % (model_path, r.returncode, r.stderr.strip()))
        plan = json.load(open(out))
        f = plan["figures"]
        res.append({
            "exit": r.returncode, "wall_seconds": wall,
            "compute_seconds": f["offline_seconds"] + f["realtime_seconds"],
            "offline_seconds": f["offline_seconds"], "clearance_seconds": f["clearance_seconds"],
            "realtime_seconds": f["realtime_seconds"], "continuous_seconds": f["continuous_seconds"],
            "shortening_seconds": (f.get("shortening") or {}).get("seconds"),
            "verdict": plan["verdict"].get("kind"), "reason": plan["verdict"].get("reason"),
            "margin": plan.get("margin"), "steps": len(plan.get("steps", [])),
        })
        if i == 0:
            first_plan = plan
    med = lambda k: statistics.median(x[k] for x in res)
    return {
        "runs": res, "exit": res[0]["exit"], "verdict": res[0]["verdict"], "reason": res[0]["reason"],
        "margin": res[0]["margin"], "steps": res[0]["steps"],
        "median_wall_seconds": med("wall_seconds"), "median_compute_seconds": med("compute_seconds"),
        "plan_qpos": [s["qpos"] for s in first_plan.get("steps", [])],
    }


def run_ompl(exe, scene, planner, seed, timeout, extra):
    cmd = [exe, "plan", scene, "--planner", planner, "--seed", str(seed), "--time", str(timeout)] + extra
    t0 = time.perf_counter()
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout + 120)
    except subprocess.TimeoutExpired:
        return {"planner": planner, "seed": seed, "solved": False, "status": "killed (no answer within the limit + 120 s)",
                "wall_seconds": time.perf_counter() - t0}
    wall = time.perf_counter() - t0
    if r.returncode not in (0, 1):
        die("fig6_ompl plan failed (exit %d): %s" % (r.returncode, r.stderr.strip()))
    d = json.loads(r.stdout.strip().splitlines()[-1])
    # The process's wall time, less the dense re-check of the solution (not part of planning).
    d["process_wall_seconds"] = wall
    d["wall_seconds"] = wall - (d.get("recheck") or {}).get("seconds", 0.0)
    return d


# ------------------------------------------------------------------ report


def fmt_s(x):
    if x is None:
        return "-"
    return "%.3f s" % x if x < 10 else "%.1f s" % x


def summarize_planner(runs):
    ok = [r for r in runs if r["solved"]]
    return {
        "successes": len(ok), "seeds": len(runs),
        "median_seconds": statistics.median(r["total_seconds"] for r in ok) if ok else None,
        "median_wall_seconds": statistics.median(r["wall_seconds"] for r in ok) if ok else None,
        "statuses": sorted({r["status"] for r in runs}),
    }


def best_planner(per):
    """Most successes, then the lowest median time of its successes."""
    cands = [(p, s) for p, s in per.items() if s["successes"]]
    if not cands:
        return None
    return min(cands, key=lambda ps: (-ps[1]["successes"], ps[1]["median_seconds"]))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--gaps", default=",".join(ALL_GAPS), help="gaps in cm, and/or 'nopath' (default: all)")
    ap.add_argument("--planners", default="RRTConnect,KPIECE1,BKPIECE1",
                    help="OMPL planners (fig6_ompl planners lists them)")
    ap.add_argument("--seeds", type=int, default=3, help="OMPL seeds per planner (1..N)")
    ap.add_argument("--timeout", type=float, default=30.0, help="OMPL time limit per run, seconds")
    ap.add_argument("--runs", type=int, default=5, help="bfa cold runs per model (median)")
    ap.add_argument("--bfa", help="bfa binary (default: $CARGO_TARGET_DIR, target/ or ~/.cache/bfa-target release build)")
    ap.add_argument("--bfa-threads", type=int, help="bfa --threads (default: bfa's, all cores; OMPL uses one)")
    ap.add_argument("--self-collision", dest="self_collision", action="store_true", default=True,
                    help="OMPL keeps non-adjacent arms apart, as bfa does by default (default)")
    ap.add_argument("--no-self-collision", dest="self_collision", action="store_false",
                    help="OMPL checks arms against the boxes only; bfa then runs with --allow-arm-contacts")
    ap.add_argument("--margin", help="OMPL safety margin in metres, or 'plan': the least clearance bfa's own plan "
                    "keeps on that gap (default: bfa's margin, cell*(sqrt(2)/2+0.3))")
    ap.add_argument("--resolution", type=float,
                    help="OMPL motion check resolution: most any arm point moves between checks (default (r+margin)/4)")
    ap.add_argument("--metric", choices=["reach", "uniform"], default="reach",
                    help="OMPL joint weights: each joint by its reach (default) or all 1")
    ap.add_argument("--projection", choices=["tip", "random"], default="tip", help="OMPL projection (KPIECE, SBL...)")
    ap.add_argument("--no-bounds", action="store_true", help="OMPL ignores bfa_bounds (bfa's grid keeps the joints inside)")
    ap.add_argument("--json", help="write the raw results here")
    a = ap.parse_args()

    gaps = [g.strip() for g in a.gaps.split(",") if g.strip()]
    for g in gaps:
        if g not in ALL_GAPS:
            die("unknown gap %r (have %s)" % (g, ", ".join(ALL_GAPS)))
    planners = [p.strip() for p in a.planners.split(",") if p.strip()]
    if a.margin not in (None, "plan"):
        try:
            float(a.margin)
        except ValueError:
            die("--margin is a number of metres or 'plan'")

    ensure_ompl()
    exe = build()
    known = subprocess.run([exe, "planners"], capture_output=True, text=True).stdout.split()
    for p in planners:
        if p not in known:
            die("unknown planner %r (have %s)" % (p, ", ".join(known)))
    bfa = find_bfa(a.bfa)
    scenes = os.path.join(BUILD, "scenes")
    os.makedirs(scenes, exist_ok=True)
    extra = ["--metric", a.metric, "--projection", a.projection]
    if a.resolution:
        extra += ["--resolution", "%.12g" % a.resolution]

    results = {
        "machine": {
            "cpu": next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "?"),
            "cores": os.cpu_count(),
        },
        "bfa": bfa,
        "settings": {k: v for k, v in vars(a).items() if k != "json"},
        "models": [],
        "loadavg_before": os.getloadavg(),
    }
    if os.getloadavg()[0] > 0.5:
        log("note: load average %.2f: other work on this machine will slow both planners" % os.getloadavg()[0])
    workdir = tempfile.mkdtemp(prefix="ompl-compare-")
    try:
        for g in gaps:
            name = "fig6_corridor_18arms_" + ("nopath" if g == "nopath" else "gap" + g)
            model = read_model(os.path.join(REPO, "models", name + ".xml"))
            thinnest = min(l["radius"] for l in model["links"])
            arm_margin = thinnest / 2  # bfa's default --arm-margin
            formula = default_margin(model["cell"])
            scene = os.path.join(scenes, name + ".scene")
            n = len(model["links"])

            log("%s: bfa x%d" % (name, a.runs))
            # Without self-collision OMPL lets arms cross; bfa's obstacle-only plan does the same.
            b = run_bfa(bfa, model["path"], a.runs, a.bfa_threads, workdir,
                        [] if a.self_collision else ["--allow-arm-contacts"])
            log("  exit %d, compute %.3f s, wall %.3f s" % (b["exit"], b["median_compute_seconds"], b["median_wall_seconds"]))
            bfa_margin = b["margin"] if b["margin"] is not None else formula
            if abs(bfa_margin - formula) > 1e-9:
                log("%s: note: bfa's margin %.6f differs from the formula's %.6f; using bfa's" % (name, bfa_margin, formula))
            # What bfa's own plan keeps, on its motion (linear in the qpos between steps, as
            # `bfa validate` replays it, no arm point moving more than a quarter radius per sample).
            write_scene(model, scene, bfa_margin, arm_margin, a.self_collision, bounds=not a.no_bounds)
            qs = b.pop("plan_qpos")
            if qs and b["exit"] == 0:
                m = check_states(exe, scene, qs, motion=True, resolution=thinnest / 4)[-1]
                b["plan_clearance"] = {"obstacle_gap": m["obstacle_gap"], "arm_gap": m["arm_gap"],
                                       "in_bounds": m["in_bounds"], "samples": m["samples"]}
            ends = check_states(exe, scene, [model["start"], model["goal"]])
            pc = b.get("plan_clearance")
            if a.margin == "plan":
                if pc:
                    margin, why = pc["obstacle_gap"] * (1 - 1e-9), "the clearance bfa's plan keeps"
                else:
                    margin, why = bfa_margin, "bfa's margin (bfa has no plan here)"
            elif a.margin is not None:
                margin, why = float(a.margin), "--margin"
            else:
                margin, why = bfa_margin, "bfa's margin"
            for k, c in zip(("start", "goal"), ends):
                if c["obstacle_gap"] <= margin:
                    log("%s: the %s keyframe keeps %.4f m from %s, %.4f m less than the margin %.4f m (%s)"
                        % (name, k, c["obstacle_gap"], c.get("closest_box"), margin - c["obstacle_gap"], margin, why))
                    if pc and b["exit"] == 0:
                        # bfa planned from it: give OMPL the clearance bfa's plan actually keeps.
                        margin = min(margin, pc["obstacle_gap"]) * (1 - 1e-9)
                        why = "the clearance bfa's plan keeps (a keyframe is inside bfa's margin)"
                        log("  OMPL uses %.4f m, %s" % (margin, why))
            write_scene(model, scene, margin, arm_margin, a.self_collision, bounds=not a.no_bounds)
            entry = {"gap": g, "model": name, "scene": os.path.relpath(scene, REPO), "margin": margin,
                     "margin_from": why, "bfa_margin": bfa_margin, "arm_margin": arm_margin,
                     "clearance": thinnest + margin}

            # The validity test on known states.
            through_wall = list(model["goal"])
            through_wall[n // 2] += 1.2  # the chain's second half swings up into wall_top
            tip_folded = list(model["start"])
            tip_folded[n - 2] = math.pi  # the curl's arm n-1 folds back over arm n-2, arm n lies on arm n-2
            checks = check_states(exe, scene, [model["start"], model["goal"], through_wall, tip_folded])
            plain = os.path.join(workdir, "plain.scene")
            write_scene(model, plain, margin, arm_margin, False, bounds=not a.no_bounds)
            tip_plain = check_states(exe, plain, [tip_folded])[0]
            sanity = {"start": checks[0], "goal": checks[1], "through_wall": checks[2], "tip_folded": checks[3],
                      "tip_folded_obstacles_only": tip_plain}
            entry["sanity"] = sanity
            if sanity["through_wall"]["valid"]:
                die("%s: a chain swung through wall_top passed the validity test" % name)
            if a.self_collision and sanity["tip_folded"]["valid"]:
                die("%s: a chain folded onto itself passed the self-collision test" % name)
            if not tip_plain["valid"]:
                die("%s: the folded chain clear of the walls failed the obstacle-only test" % name)
            entry["bfa"] = b

            entry["ompl"] = {}
            for p in planners:
                runs = []
                for seed in range(1, a.seeds + 1):
                    r = run_ompl(exe, scene, p, seed, a.timeout, extra)
                    log("  %s seed %d: %s in %.3f s" % (p, seed, r["status"], r.get("total_seconds", r["wall_seconds"])))
                    runs.append(r)
                entry["ompl"][p] = {"runs": runs, "summary": summarize_planner(runs)}
            results["models"].append(entry)
    finally:
        shutil.rmtree(workdir, ignore_errors=True)

    results["loadavg_after"] = os.getloadavg()
    print(report(results, a))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(results, f, indent=1)
            f.write("\n")


def report(results, a):
    out = []
    s = results["settings"]
    out.append("OMPL %s over %d seed(s), %g s limit; bfa cold, median of %d process(es)%s; self-collision %s; "
               "machine: %s, %d cores" % (",".join(s["planners"].split(",")), s["seeds"], s["timeout"], s["runs"],
                                          " with --threads %d" % s["bfa_threads"] if s["bfa_threads"] else "",
                                          "on" if s["self_collision"] else "off", results["machine"]["cpu"],
                                          results["machine"]["cores"]))
    out.append("Load average before / after: %.2f / %.2f. OMPL margin: %s." % (
        results["loadavg_before"][0], results["loadavg_after"][0],
        ", ".join(sorted({m["margin_from"] for m in results["models"]}))))
    out.append("")
    out.append("| gap | OMPL best (planner, median of successes, successes/seeds) | bfa cold compute | bfa cold wall "
               "| ratio OMPL/bfa compute | ratio OMPL/bfa wall |")
    out.append("|---|---|---|---|---|---|")
    for m in results["models"]:
        b = m["bfa"]
        gap = "nopath (10 cm)" if m["gap"] == "nopath" else m["gap"] + " cm"
        per = {p: v["summary"] for p, v in m["ompl"].items()}
        best = best_planner(per)
        bfa_c, bfa_w = b["median_compute_seconds"], b["median_wall_seconds"]
        if b["exit"] == 3:
            sts = sorted({st for v in per.values() for st in v["statuses"]})
            out.append("| %s | no solution: %s | %s (exit 3, no path at this grid) | %s | - | - |"
                       % (gap, "; ".join(sts), fmt_s(bfa_c), fmt_s(bfa_w)))
            continue
        bfa_note = "" if b["exit"] == 0 else " (exit %d)" % b["exit"]
        if best is None:
            out.append("| %s | none within %g s (0/%d each) | %s%s | %s | > %.0fx | > %.0fx |"
                       % (gap, s["timeout"], s["seeds"], fmt_s(bfa_c), bfa_note, fmt_s(bfa_w),
                          s["timeout"] / bfa_c, s["timeout"] / bfa_w))
            continue
        p, st = best
        out.append("| %s | %s, %s, %d/%d | %s%s | %s | %.1fx | %.1fx |"
                   % (gap, p, fmt_s(st["median_seconds"]), st["successes"], st["seeds"], fmt_s(bfa_c), bfa_note,
                      fmt_s(bfa_w), st["median_seconds"] / bfa_c, st["median_wall_seconds"] / bfa_w))
    out.append("")
    out.append("Per planner (median time of the successes; OMPL time = setup + solve in the process):")
    out.append("")
    out.append("| gap | planner | successes | median | fastest | slowest | median checks | OMPL path min obstacle gap / arm gap |")
    out.append("|---|---|---|---|---|---|---|---|")
    for m in results["models"]:
        for p, v in m["ompl"].items():
            ok = [r for r in v["runs"] if r["solved"]]
            ts = [r["total_seconds"] for r in ok]
            gaps_ = ("%.4f / %.4f m" % (min(r["recheck"]["obstacle_gap"] for r in ok),
                                        min(r["recheck"]["arm_gap"] for r in ok))) if ok else "-"
            out.append("| %s | %s | %d/%d | %s | %s | %s | %s | %s |" % (
                m["gap"], p, len(ok), len(v["runs"]), fmt_s(statistics.median(ts) if ts else None),
                fmt_s(min(ts) if ts else None), fmt_s(max(ts) if ts else None),
                "%d" % statistics.median(r["validity_checks"] for r in ok) if ok else "-", gaps_))
    out.append("")
    out.append("Validity test and bfa's own plans (gaps are capsule surface distances; required: obstacle > margin, "
               "arm >= arm margin):")
    out.append("")
    out.append("| gap | margin / arm margin | start obstacle gap | goal obstacle gap | through wall | tip folded onto itself "
               "(this test / obstacles only) | bfa plan min obstacle gap / arm gap |")
    out.append("|---|---|---|---|---|---|---|")
    for m in results["models"]:
        sn, b = m["sanity"], m["bfa"]
        v = lambda c: "valid" if c["valid"] else "invalid"
        pc = b.get("plan_clearance")
        out.append("| %s | %.4f / %.4f m | %.4f m (%s) | %.4f m (%s) | %s | %s / %s | %s |" % (
            m["gap"], m["margin"], m["arm_margin"], sn["start"]["obstacle_gap"], v(sn["start"]),
            sn["goal"]["obstacle_gap"], v(sn["goal"]), v(sn["through_wall"]), v(sn["tip_folded"]),
            v(sn["tip_folded_obstacles_only"]),
            ("%.4f / %.4f m" % (pc["obstacle_gap"], pc["arm_gap"])) if pc else "-"))
    return "\n".join(out)


if __name__ == "__main__":
    main()
