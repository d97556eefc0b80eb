//! The `bfa` command line. Exit codes: 0 success, 1 collisions found (check: a regression),
//! 2 bad input (check: a broken case file), 3 no path exists at this resolution, 4 no path
//! found that keeps the arms of different manipulators apart (the obstacles allow one).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cli;
use cli::{cap_threads, parse_arm_margin, parse_bytes, parse_limit, parse_threads, use_threads};

/// Exit code: success.
const EXIT_OK: u8 = 0;
/// Exit code: the check ran and found collisions.
const EXIT_COLLISION: u8 = 1;
/// Exit code: bad input (unreadable file, model outside the convention, bad flags).
const EXIT_BAD_INPUT: u8 = 2;
/// Exit code: no path exists at this resolution.
const EXIT_NO_PATH: u8 = 3;
/// Exit code: the obstacles allow a path, but none was found that keeps the arms apart and the
/// joints inside their ranges.
const EXIT_NO_ARM_CLEAR_PATH: u8 = 4;

#[derive(Parser, Debug)]
#[command(
    name = "bfa",
    version,
    about = "Backtrack-free path planning for cooperating manipulators, with MuJoCo validation",
    long_about = "bfa plans collision-free motions for serial manipulators among obstacles with the \
Backtrack Free path planning Algorithm (BFA), proves when no motion exists at a grid resolution, \
replays plans in MuJoCo 3.17.0 to classify every contact, and records them for Rerun.\n\n\
Models are MJCF files following the convention in models/README.md.",
    after_help = "Exit codes:\n  0  success (plan: a path was found; validate: clear)\n  1  collisions found (inspect, validate); a case differs from its expectation (check)\n  2  bad input: unreadable or invalid model or plan, a keyframe in collision or outside a joint's\n     range, a cell larger than an arm, a grid over the memory limit, a plan made for another\n     model, a broken case file (check), bad flags\n  3  no path exists at this resolution (plan)\n  4  the obstacles allow a path, but none was found that keeps the arms apart and the joints\n     inside their ranges (plan; the reason says when a search of all arms of a chain of at\n     most 6 proved there is none; --allow-arm-contacts gives the obstacle-only plan)\n\n\
Contacts between arms: each manipulator planned on its own keeps its arms apart (the pairs MuJoCo lets collide, \
at least --arm-margin apart in the continuous plan); independent manipulators move one at a time with the others \
parked; the group holding a work-piece keeps its arms apart from each other and from the work-piece (exit 4 when \
no arm-clear path is found; --allow-arm-contacts: as the paper, arms may meet). Joint ranges: a keyframe outside one \
is bad input; every manipulator (alone or holding a work-piece) keeps its limited hinges, and the limited ball joints \
of a chain straight at rest, inside their ranges; where no path stays inside them it is exit 3 (exact on the grid); \
any other plan that leaves a range is refused (exit 4: ball joints of a chain bent at rest are only checked)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Load a model, summarise its manipulators and obstacles, and check the start and goal
    /// keyframes for contacts in MuJoCo.
    Inspect {
        /// MJCF model file.
        model: PathBuf,
    },
    /// Plan a collision-free motion from the `start` to the `goal` keyframe with BFA, or
    /// prove that none exists at this grid resolution (exit 3, with the reason). Manipulators
    /// that hold a work-piece (connect grasps) are planned together over its poses; the others
    /// on their own, keeping their arms apart (exit 4 when no arm-clear path is found). The
    /// path is then shortened (unless --no-shorten) and every step gets a time `t`.
    Plan {
        /// MJCF model file.
        model: PathBuf,
        /// Grid cell in metres (default: the model's bfa_cell, else 0.05).
        #[arg(long)]
        cell: Option<f64>,
        /// Safety margin added to every arm radius, metres (default: cell * (sqrt(D)/2 + 0.3)).
        #[arg(long)]
        margin: Option<f64>,
        /// Write the plan (JSON) here; default: standard output.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads (default: all cores; more than the cores are capped, with a note).
        /// The plan is the same for any count.
        #[arg(long, value_name = "N", value_parser = parse_threads)]
        threads: Option<usize>,
        /// Memory limit for the planner's large tables, e.g. 512M or 4G (default: the
        /// available memory): the clearance tables and towers are estimated and refused (exit
        /// 2) before any is built, and the cooperative product search stops (exit 2) before
        /// it outgrows what they leave.
        #[arg(long, value_parser = parse_bytes)]
        max_memory: Option<u64>,
        /// No progress bars or summary on stderr (errors and no-path reasons still print).
        #[arg(long)]
        quiet: bool,
        /// Look at the obstacles only, as the paper's BFA does: arms may cross each other and
        /// the work-piece, independent manipulators move side by side, joint ranges are not
        /// kept. Default: the following keeps the arms apart (within a manipulator, between
        /// manipulators, from the work-piece) and joints inside their ranges, independent
        /// manipulators move one at a time with the others parked (exit 4 when none is found).
        #[arg(long)]
        allow_arm_contacts: bool,
        /// Gap kept between the capsules of any two arms MuJoCo lets collide, in metres
        /// (default: half the thinnest arm radius, which covers the motion between two of
        /// the harness's checks).
        #[arg(long, value_name = "METRES", value_parser = parse_arm_margin, conflicts_with = "allow_arm_contacts")]
        arm_margin: Option<f64>,
        /// Keep the grid walk's motion as it is. Default: shorten it with straight joint-space
        /// shortcuts that keep every guarantee of the plan (obstacle margin, arms apart, joint
        /// ranges; a held group's chains stay closed, its work-piece moving straight; locus- or
        /// attitude-constrained manipulators keep their motion). Either way every step gets a
        /// time.
        #[arg(long)]
        no_shorten: bool,
        /// Joint speed limit of the plan's times, rad/s (default 1.0).
        #[arg(long, value_name = "RAD_PER_S", value_parser = parse_limit)]
        joint_speed: Option<f64>,
        /// Joint acceleration limit of the plan's times, rad/s² (default 2.0).
        #[arg(long, value_name = "RAD_PER_S2", value_parser = parse_limit)]
        joint_accel: Option<f64>,
    },
    /// Replay a plan kinematically in MuJoCo (substeps between steps), classify every
    /// contact (arm-obstacle, self, inter-manipulator, work-piece), cross-check arm-obstacle
    /// contacts with parry3d, and report. Exit 0 when clear, 1 with collision events.
    Validate {
        /// MJCF model file the plan was made for.
        model: PathBuf,
        /// Plan file (from `bfa plan`).
        plan: PathBuf,
        /// Write the report (JSON) here.
        #[arg(long)]
        report: Option<PathBuf>,
        /// Contacts shallower than this are not events (metres).
        #[arg(long, default_value_t = 1e-4)]
        tolerance: f64,
        /// Worker threads (default: all cores; more than the cores are capped, with a note).
        /// The report is the same for any count.
        #[arg(long, value_name = "N", value_parser = parse_threads)]
        threads: Option<usize>,
    },
    /// Record a plan (and its validation report) for the Rerun viewer: obstacles, arms per
    /// step, contacts, clearance plots, reachable sets of a no-path verdict. Use --save FILE
    /// to write an .rrd file; without it a viewer is spawned (or use --connect).
    Record {
        /// MJCF model file the plan was made for.
        model: PathBuf,
        /// Plan file (from `bfa plan`).
        plan: PathBuf,
        /// Validation report (from `bfa validate --report`), for contacts and clearance.
        #[arg(long)]
        report: Option<PathBuf>,
        #[command(flatten)]
        rerun: rerun::clap::RerunArgs,
    },
    /// Run the collision-regression suite: plan and validate every case (JSON files naming a
    /// model and its expected outcome, see validation/README.md), cases in parallel; one line
    /// per case and a summary table. A failing case is recorded for Rerun.
    #[command(
        after_help = "Exit codes:\n  0  every case meets its expectation (with --bless: every case was blessed)\n  1  a regression: some case differs from its expectation (the line says what changed and\n     names the recording)\n  2  a broken case file (invalid JSON, unknown field, missing model, a model or setting the\n     planner rejects) or bad flags; the message names the file\n\n\
Examples:\n  bfa check validation/\n  bfa check validation/ --shard 2/3 --junit junit.xml --record-failures failures/\n  bfa check validation/ --bless"
    )]
    Check {
        /// Case files, or folders whose *.json files are cases (not recursive).
        #[arg(required = true)]
        paths: Vec<PathBuf>,
        /// Write JUnit XML here (one testcase per case).
        #[arg(long, value_name = "FILE")]
        junit: Option<PathBuf>,
        /// Run only shard I of N: with the cases sorted by name, case k (from 0) is in shard
        /// k mod N + 1, so the shards 1/N .. N/N cover every case exactly once.
        #[arg(long, value_name = "I/N")]
        shard: Option<bfa::check::Shard>,
        /// Cases at once, as worker threads shared with the planner and harness, at least 1
        /// (default: all cores; more than the cores are capped). Results are the same for any
        /// count.
        #[arg(long, value_name = "N", value_parser = parse_threads)]
        jobs: Option<usize>,
        /// Rewrite the expectations from the current results and print what changed.
        #[arg(long)]
        bless: bool,
        /// Write the plan, report and Rerun recording (<case>.rrd) of every failing case here.
        #[arg(long, value_name = "DIR", default_value = "recordings/check")]
        record_failures: PathBuf,
        /// Write every case's plan (<case>.plan.json, timing figures zeroed so runs compare
        /// byte for byte) and report (<case>.report.json) here.
        #[arg(long, value_name = "DIR")]
        keep_plans: Option<PathBuf>,
        /// Only list the cases (of the shard) and exit.
        #[arg(long)]
        list: bool,
        /// Memory limit of the whole run, e.g. 2G (default: the available memory): each case
        /// plans under its share (the limit divided by --jobs), as `bfa plan --max-memory`.
        #[arg(long, value_parser = parse_bytes)]
        max_memory: Option<u64>,
    },
    /// Plan the paper's scenes (or the given models) several times and print a table of
    /// off-line and real-time seconds, steps, tower nodes and memory (medians), with the
    /// same plan's time with --allow-arm-contacts beside it (the cost of keeping arms apart).
    Bench {
        /// Models to run (default: the paper's scenes and benchmark chains in models/).
        models: Vec<PathBuf>,
        /// Runs per model (the median is reported). The planner table takes them in rounds
        /// over all models, so a change in load falls on every row alike.
        #[arg(long, default_value_t = 5)]
        repeat: usize,
        /// Worker threads (default: all cores; more than the cores are capped, with a note).
        #[arg(long, value_name = "N", value_parser = parse_threads)]
        threads: Option<usize>,
        /// Run only these parts (default: all): planner (the table), harness, coop, record,
        /// cold (each model as a fresh `bfa plan` process against the same plan warm, stage
        /// by stage).
        #[arg(long, value_delimiter = ',', value_parser = ["planner", "harness", "coop", "record", "cold"])]
        only: Vec<String>,
        /// Memory limit of every plan made, as `bfa plan --max-memory` (not the coop scene).
        #[arg(long, value_parser = parse_bytes)]
        max_memory: Option<u64>,
    },
}

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// No transparent huge pages (a hint): the kernel zeroed 2 MiB on each first touch of the
/// planner's small tables (a fresh `bfa plan` of fig. 6 at 60 cm peaked at 81 MiB, 31 without).
fn no_huge_pages() {
    #[cfg(target_os = "linux")]
    // SAFETY: PR_SET_THP_DISABLE takes plain integers and touches no memory of ours.
    unsafe {
        libc::prctl(libc::PR_SET_THP_DISABLE, 1, 0, 0, 0);
    }
}

fn main() -> ExitCode {
    no_huge_pages();
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() {
                EXIT_BAD_INPUT
            } else {
                EXIT_OK
            };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let result = match cli.command {
        Command::Inspect { model } => inspect(&model),
        Command::Plan {
            model,
            cell,
            margin,
            out,
            threads,
            max_memory,
            quiet,
            allow_arm_contacts,
            arm_margin,
            no_shorten,
            joint_speed,
            joint_accel,
        } => {
            use_threads(threads);
            let opts = bfa::plan::PlanOptions {
                cell,
                margin,
                max_memory,
                allow_arm_contacts,
                arm_margin,
                no_shorten,
                joint_speed,
                joint_accel,
            };
            plan_cmd(&model, &opts, out.as_deref(), quiet)
        }
        Command::Validate {
            model,
            plan,
            report,
            tolerance,
            threads,
        } => {
            use_threads(threads);
            validate_cmd(&model, &plan, report.as_deref(), tolerance)
        }
        Command::Record {
            model,
            plan,
            report,
            rerun,
        } => record_cmd(&model, &plan, report.as_deref(), &rerun),
        Command::Check {
            paths,
            junit,
            shard,
            jobs,
            bless,
            record_failures,
            keep_plans,
            list,
            max_memory,
        } => check_cmd(CheckArgs {
            paths,
            junit,
            shard,
            jobs,
            bless,
            record_failures,
            keep_plans,
            list,
            max_memory,
        }),
        Command::Bench {
            models,
            repeat,
            threads,
            only,
            max_memory,
        } => {
            use_threads(threads);
            bench_cmd(models, (repeat, threads, max_memory), &only)
        }
    };
    match result {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(EXIT_BAD_INPUT)
        }
    }
}

fn inspect(path: &std::path::Path) -> anyhow::Result<u8> {
    let model = bfa::mjcf::load(path)?;
    let s = &model.scene;
    println!(
        "model '{}' ({}), sha256 {}",
        s.model_name,
        match s.dim {
            bfa::scene::Dim::Planar { z } => format!("planar, z = {z}"),
            bfa::scene::Dim::Spatial => "spatial".to_string(),
        },
        s.model_sha256
    );
    for m in &s.manipulators {
        let lengths: Vec<String> = m.arms.iter().map(|a| format!("{:.3}", a.length)).collect();
        println!(
            "  manipulator '{}': {} arms (lengths {} m), base ({:.3}, {:.3}, {:.3})",
            m.name,
            m.arms.len(),
            lengths.join(", "),
            m.base.x,
            m.base.y,
            m.base.z
        );
    }
    println!("  {} obstacles", s.obstacles.len());
    if let Some(w) = &s.workpiece {
        println!(
            "  work-piece '{}': {} geoms, held by {}",
            w.body,
            w.geoms.len(),
            w.grasps
                .iter()
                .map(|g| format!("'{}' ({})", s.manipulators[g.manipulator].name, g.equality))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    for c in &s.constraints {
        println!("  constraint '{}'", c.label());
    }
    let mut probe = bfa::harness::Probe::new(&model.mj);
    let mut code = EXIT_OK;
    for key in ["start", "goal"] {
        let qpos = keyframe_qpos(&model, key);
        let contacts = probe.contacts_at(&qpos)?;
        // A holding arm touching the work-piece is the grasp, not a collision.
        let grasp: Vec<(String, String)> = s
            .workpiece
            .iter()
            .flat_map(|w| {
                w.grasps.iter().map(|g| {
                    let arm = s.manipulators[g.manipulator].arms.last().expect("arms");
                    (w.body.clone(), arm.body.clone())
                })
            })
            .collect();
        let is_grasp = |a: &str, b: &str| {
            grasp
                .iter()
                .any(|(w, h)| (a == w && b == h) || (a == h && b == w))
        };
        let touching: Vec<_> = contacts
            .iter()
            .filter(|c| c.dist < 0.0 && !is_grasp(&c.body1, &c.body2))
            .collect();
        if touching.is_empty() {
            println!("  keyframe '{key}': clear");
        } else {
            code = EXIT_COLLISION;
            println!("  keyframe '{key}': {} contacts", touching.len());
            for c in touching {
                println!(
                    "    {} ({}) - {} ({}): depth {:.4} m at ({:.3}, {:.3}, {:.3})",
                    c.geom1, c.body1, c.geom2, c.body2, -c.dist, c.pos[0], c.pos[1], c.pos[2]
                );
            }
        }
    }
    Ok(code)
}

fn plan_cmd(
    path: &std::path::Path,
    opts: &bfa::plan::PlanOptions,
    out: Option<&std::path::Path>,
    quiet: bool,
) -> anyhow::Result<u8> {
    let t0 = std::time::Instant::now();
    let model = bfa::mjcf::load(path)?;
    let load_seconds = t0.elapsed().as_secs_f64();
    let bar = cli::arms_bar(quiet);
    // The planner runs on a worker of the pool: its parallel parts then share their work
    // with the other workers directly, instead of handing each part over from this thread.
    let planned = rayon::scope(|_| {
        bfa::plan::plan(&model.scene, opts, |p| match p {
            bfa::plan::Progress::Clearance { done, total } => {
                bar.set_message("clearance");
                bar.set_length(total as u64);
                bar.set_position(done as u64);
            }
            bfa::plan::Progress::Tower { done, total } => {
                bar.set_message("tower");
                bar.set_length(total as u64);
                bar.set_position(done as u64);
            }
        })
    });
    let mut plan = planned?;
    bar.finish_and_clear();
    plan.figures.load_seconds = load_seconds;
    let json = serde_json::to_string_pretty(&plan)?;
    match out {
        Some(p) => std::fs::write(p, json + "\n")
            .map_err(|e| anyhow::anyhow!("cannot write the plan to {}: {e}", p.display()))?,
        None => println!("{json}"),
    }
    let f = &plan.figures;
    match &plan.verdict {
        bfa::planfile::VerdictInfo::Path => {
            if !quiet {
                eprintln!(
                    "path: {} steps; off-line {:.3} s (clearance {:.3} s), real-time {:.3} s, continuous {:.3} s; tower {:.1} MiB; max joint deviation {:.4} m",
                    plan.steps.len(),
                    f.offline_seconds,
                    f.clearance_seconds,
                    f.realtime_seconds,
                    f.continuous_seconds,
                    f.tower_bytes as f64 / (1u64 << 20) as f64,
                    f.max_joint_deviation
                );
                if let Some(s) = &f.shortening {
                    eprintln!(
                        "{}: joint-space length {:.2} rad ({} steps) -> {:.2} rad ({} steps), {:.3} s; duration {:.2} s at {} rad/s, {} rad/s²",
                        if s.shortened {
                            "shortened"
                        } else {
                            "not shortened (--no-shorten)"
                        },
                        s.length_before,
                        s.steps_before,
                        s.length_after,
                        plan.steps.len(),
                        s.seconds,
                        s.duration_seconds,
                        s.joint_speed,
                        s.joint_accel
                    );
                }
            }
            Ok(EXIT_OK)
        }
        bfa::planfile::VerdictInfo::NoPath {
            reason,
            arm_contact,
            ..
        } => {
            eprintln!("{reason}");
            Ok(if *arm_contact {
                EXIT_NO_ARM_CLEAR_PATH
            } else {
                EXIT_NO_PATH
            })
        }
    }
}

/// Read a plan file, with errors that say what is wrong with it.
fn read_plan(path: &std::path::Path) -> anyhow::Result<bfa::planfile::PlanFile> {
    Ok(bfa::planfile::read(path)?)
}

fn validate_cmd(
    model_path: &std::path::Path,
    plan_path: &std::path::Path,
    report_path: Option<&std::path::Path>,
    tolerance: f64,
) -> anyhow::Result<u8> {
    if !tolerance.is_finite() || tolerance < 0.0 {
        anyhow::bail!("--tolerance {tolerance} must be a non-negative number of metres");
    }
    let model = bfa::mjcf::load(model_path)?;
    let plan = read_plan(plan_path)?;
    let opts = bfa::harness::ValidateOptions {
        tolerance,
        ..Default::default()
    };
    let report = bfa::harness::validate(&model, &plan, &opts)
        .map_err(|e| anyhow::anyhow!("{}: {e}", plan_path.display()))?;
    if let Some(p) = report_path {
        std::fs::write(p, serde_json::to_string_pretty(&report)? + "\n")
            .map_err(|e| anyhow::anyhow!("cannot write the report to {}: {e}", p.display()))?;
    }
    println!(
        "{}: {} steps, {} checks (no arm point moves more than {:.4} m between checks)",
        plan_path.display(),
        report.steps,
        report.checks,
        report.max_motion_per_check
    );
    for (name, c) in &report.classes {
        match &c.worst {
            None => println!("  {name:<19} 0 events"),
            Some(w) => println!(
                "  {name:<19} {} events; first at step {} ({} - {}), worst depth {:.4} m at step {} ({} - {})",
                c.count,
                c.first.as_ref().map_or(0, |f| f.step),
                c.first.as_ref().map_or("", |f| f.geom1.as_str()),
                c.first.as_ref().map_or("", |f| f.geom2.as_str()),
                w.depth,
                w.step,
                w.geom1,
                w.geom2
            ),
        }
    }
    for (name, c) in &report.min_clearance {
        println!(
            "  min clearance {name:<19} {:.4} m at step {} ({} - {})",
            c.distance, c.step, c.geom1, c.geom2
        );
    }
    if let Some(r) = report.closure_residual {
        println!("  closure residual (tips vs grasp points, worst step) {r:.1e} m");
    }
    if !report.joint_range_violations.is_empty() {
        println!(
            "  {} joint-range violations",
            report.joint_range_violations.len()
        );
    }
    if report.disagreements > 0 {
        println!(
            "  MuJoCo and parry3d disagree on {} checks; first: {}",
            report.disagreements,
            report.first_disagreement.as_deref().unwrap_or("")
        );
    }
    println!(
        "  verdict: {}",
        if report.clear { "clear" } else { "COLLISIONS" }
    );
    Ok(if report.clear {
        EXIT_OK
    } else {
        EXIT_COLLISION
    })
}

fn record_cmd(
    model_path: &std::path::Path,
    plan_path: &std::path::Path,
    report_path: Option<&std::path::Path>,
    args: &rerun::clap::RerunArgs,
) -> anyhow::Result<u8> {
    let model = bfa::mjcf::load(model_path)?;
    let plan = read_plan(plan_path)?;
    // The check `validate` makes, before anything is written (a bad plan leaves no file).
    bfa::harness::check_plan_fits(&model, &plan)
        .map_err(|e| anyhow::anyhow!("{}: {e}", plan_path.display()))?;
    let report: Option<bfa::harness::Report> = match report_path {
        None => None,
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| anyhow::anyhow!("{}: cannot read the report: {e}", p.display()))?;
            let r: bfa::harness::Report = serde_json::from_str(&text)
                .map_err(|e| anyhow::anyhow!("{}: not a bfa report: {e}", p.display()))?;
            bfa::record::check_report(&model, &plan, &r)
                .map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
            Some(r)
        }
    };
    let (rec, _guard) = args.init("bfa")?;
    bfa::record::record(&rec, &model, &plan, report.as_ref())?;
    rec.flush_blocking()?;
    eprintln!(
        "recorded {} steps of {}",
        plan.steps.len(),
        plan_path.display()
    );
    Ok(EXIT_OK)
}

/// The flags of `bfa check`.
struct CheckArgs {
    paths: Vec<PathBuf>,
    junit: Option<PathBuf>,
    shard: Option<bfa::check::Shard>,
    jobs: Option<usize>,
    bless: bool,
    record_failures: PathBuf,
    keep_plans: Option<PathBuf>,
    list: bool,
    max_memory: Option<u64>,
}

fn check_cmd(a: CheckArgs) -> anyhow::Result<u8> {
    use bfa::check;
    use std::io::Write;
    // Output goes through here so a closed pipe (`bfa check ... | head`) is not a panic.
    let say = |line: &str| {
        let _ = writeln!(std::io::stdout().lock(), "{line}");
    };
    let mut entries = check::discover(&a.paths);
    let found = entries.len();
    if let Some(s) = a.shard {
        entries = check::select_shard(entries, s);
    }
    let shard = a.shard.map(|s| format!(" (shard {s})")).unwrap_or_default();
    if a.list {
        for e in &entries {
            say(&format!("{}\t{}", e.name, e.path.display()));
        }
        return Ok(EXIT_OK);
    }
    if found == 0 {
        anyhow::bail!(
            "no case files (*.json) in {}",
            a.paths
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let t0 = std::time::Instant::now();
    let opts = check::RunOptions {
        jobs: a.jobs.map_or(0, |n| cap_threads("--jobs", n)),
        record_failures: Some(a.record_failures),
        keep_plans: a.keep_plans,
        max_memory: a.max_memory,
    };
    let results = check::run(&entries, &opts, say)?;
    let wall = t0.elapsed().as_secs_f64();
    say("");
    say(check::table(&results).trim_end());
    let (passed, failed, broken) = check::tally(&results);
    say(&format!(
        "{} cases{shard}: {passed} ok, {failed} failed, {broken} broken; {wall:.1} s",
        results.len()
    ));
    if let Some(p) = &a.junit {
        let suite = format!("bfa check{shard}");
        std::fs::write(p, check::junit(&suite, &results))
            .map_err(|e| anyhow::anyhow!("cannot write the JUnit file {}: {e}", p.display()))?;
    }
    if a.bless {
        let changed = check::bless(&entries, &results)?;
        if changed.is_empty() {
            say("bless: no expectation changed");
        }
        for (name, path, lines) in &changed {
            say(&format!("blessed {name} ({}):", path.display()));
            for l in lines {
                say(&format!("  {l}"));
            }
        }
        return Ok(if broken > 0 { EXIT_BAD_INPUT } else { EXIT_OK });
    }
    Ok(if broken > 0 {
        EXIT_BAD_INPUT
    } else if failed > 0 {
        EXIT_COLLISION
    } else {
        EXIT_OK
    })
}

fn bench_cmd(
    models: Vec<PathBuf>,
    (repeat, threads, max_memory): (usize, Option<usize>, Option<u64>),
    only: &[String],
) -> anyhow::Result<u8> {
    let part = |p: &str| only.is_empty() || only.iter().any(|o| o == p);
    let models = if models.is_empty() {
        bfa::bench::default_models(std::path::Path::new("models"))
    } else {
        models
    };
    if models.is_empty() {
        anyhow::bail!("no models to run (run from the project folder, or name the models)");
    }
    if part("planner") {
        let rows = bfa::bench::run_all(&models, (repeat, max_memory), |m| eprintln!("bench: {m}"))?;
        print!("{}", bfa::bench::table(&rows));
    }
    if part("cold") {
        let exe = std::env::current_exe()?;
        let rows =
            bfa::bench::cold::cold_rows(&models, &exe, (repeat, threads, max_memory), |m| {
                eprintln!("bench: {m}")
            })?;
        print!("{}", bfa::bench::cold::cold_table(&rows));
    }
    if part("harness") {
        println!(
            "\nharness (one thread): checks/s of validate vs a bare mj_kinematics + mj_collision loop"
        );
    }
    for name in [
        "fig6_corridor_18arms_gap20",
        "three_manipulators",
        "two_manipulators",
    ] {
        let m = std::path::Path::new("models").join(format!("{name}.xml"));
        if !m.exists() || !part("harness") {
            continue;
        }
        let (checks, v, b) = bfa::bench::harness_rate(&m, (repeat, max_memory))?;
        println!(
            "  {name:<28} {checks} checks: validate {:.0}/s, bare loop {:.0}/s, overhead {:.2}x (target <= 1.3x)",
            checks as f64 / v,
            checks as f64 / b,
            v / b
        );
    }
    if part("coop") {
        println!("\ncooperative towers: off-line seconds on 1 vs 2 threads (target >= 1.7x)");
    }
    for name in ["fig8_three_point", "fig11_plate"] {
        let m = std::path::Path::new("models").join(format!("{name}.xml"));
        if !m.exists() || !part("coop") {
            continue;
        }
        let (one, two) = bfa::bench::thread_scaling(&m, (repeat, max_memory))?;
        println!(
            "  {name:<28} 1 thread {one:.4} s, 2 threads {two:.4} s, speed-up {:.2}x",
            one / two
        );
    }
    if part("coop") {
        println!(
            "\ncooperative planning against the number of arms (M manipulators x N arms of 0.3 m holding one point, free space, 81 x 81 grid, obstacle-only; target: linear)"
        );
    }
    for m in (2..=4).filter(|_| part("coop")) {
        let mut row = format!("  M = {m}:");
        for n in 2..=6 {
            match bfa::bench::coop_scaling(m, n, repeat) {
                Ok((secs, steps)) => {
                    row += &format!(
                        "  N={n} ({} arms) {secs:.3} s = {:.4} s/arm, {steps} steps;",
                        m * n,
                        secs / (m * n) as f64
                    )
                }
                // Two thin shells do not always meet at a grid point: no closed keyframe.
                Err(e) => row += &format!("  N={n}: n/a ({e});"),
            }
        }
        println!("{row}");
    }
    let corridor = std::path::Path::new("models/fig6_corridor_18arms_gap20.xml");
    if corridor.exists() && part("record") {
        let (p, v, r) = bfa::bench::chain_seconds(corridor, (repeat, max_memory))?;
        println!(
            "\nrecording cost on the 18-arm corridor (gap 20): plan {p:.4} s, validate {v:.4} s, record {r:.4} s = {:.1}% of plan + validate (target <= 10%)",
            100.0 * r / (p + v)
        );
    }
    if let Some(peak) = bfa::plan::peak_rss() {
        println!(
            "peak resident memory of the run: {:.1} MiB",
            peak as f64 / (1u64 << 20) as f64
        );
    }
    println!("threads: {}", rayon::current_num_threads());
    Ok(EXIT_OK)
}

fn keyframe_qpos(model: &bfa::mjcf::LoadedModel, key: &str) -> Vec<f64> {
    bfa::mjcf::keyframe_qpos(model, key).expect("keyframes are checked on load")
}
