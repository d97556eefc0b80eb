//! Rerun recordings: decoded with rerun's own decoder, a recording holds the documented entity
//! paths, one `step` per plan step, the report's contact classes, and for a no-path verdict
//! the reachable sets.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use bfa::harness::{ValidateOptions, validate};
use bfa::mjcf::load;
use bfa::plan::{PlanOptions, plan};
use rerun::external::re_log_encoding::DecoderApp;
use rerun::log::{Chunk, LogMsg};

use crate::common::model_path;

/// Entity path -> the `step` values logged for it (empty for static data).
fn decode(rrd: &Path) -> BTreeMap<String, BTreeSet<i64>> {
    let file = std::io::BufReader::new(std::fs::File::open(rrd).unwrap());
    let mut out: BTreeMap<String, BTreeSet<i64>> = BTreeMap::new();
    for msg in DecoderApp::decode_eager(file).unwrap() {
        if let LogMsg::ArrowMsg(_, arrow) = msg.unwrap() {
            let chunk = Chunk::from_arrow_msg(&arrow).unwrap();
            let entry = out.entry(chunk.entity_path().to_string()).or_default();
            if let Some(col) = chunk.timelines().get(&"step".into()) {
                entry.extend(col.times_raw().iter().copied());
            }
        }
    }
    out
}

#[test]
fn a_recording_holds_the_scene_the_steps_and_the_reports_contacts() {
    let path = model_path("fig5_corridor_8arms.xml");
    let m = load(&path).unwrap();
    let obstacle_only = PlanOptions {
        allow_arm_contacts: true,
        ..PlanOptions::default()
    };
    let p = plan(&m.scene, &obstacle_only, |_| {}).unwrap();
    let r = validate(&m, &p, &ValidateOptions::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("fig5.rrd");
    bfa::record::save(&rrd, &m, &p, Some(&r)).unwrap();
    let e = decode(&rrd);
    for o in &m.scene.obstacles {
        assert!(
            e.contains_key(&format!("/world/obstacles/{}", o.name)),
            "obstacle {} in {:?}",
            o.name,
            e.keys()
        );
    }
    assert!(e.contains_key("/world/bounds") && e.contains_key("/world/bases"));
    let man = &m.scene.manipulators[0];
    for k in 1..=man.arms.len() {
        let steps = &e[&format!("/manipulators/{}/arm{k}", man.name)];
        assert_eq!(
            steps.len(),
            p.steps.len(),
            "one capsule per step for arm {k}"
        );
        assert_eq!(*steps.iter().next_back().unwrap(), p.steps.len() as i64 - 1);
    }
    // Contact entities are exactly the classes with events in the report.
    let in_report: BTreeSet<String> = r
        .classes
        .iter()
        .filter(|(_, c)| c.count > 0)
        .map(|(k, _)| format!("/contacts/{k}"))
        .collect();
    let in_rrd: BTreeSet<String> = e
        .keys()
        .filter(|k| k.starts_with("/contacts/"))
        .cloned()
        .collect();
    assert_eq!(in_rrd, in_report);
    assert!(
        !in_report.is_empty(),
        "the folded corridor chain shows self contacts"
    );
    for (class, c) in &r.classes {
        if let Some(w) = &c.worst {
            assert!(e[&format!("/contacts/{class}")].contains(&(w.step as i64)));
        }
        // Every listed contact of the class is on the timeline at its step.
        let steps: BTreeSet<i64> = r
            .events
            .iter()
            .filter(|ev| ev.class.name() == class)
            .map(|ev| ev.step as i64)
            .collect();
        if !steps.is_empty() {
            assert_eq!(e[&format!("/contacts/{class}")], steps, "{class}");
        }
    }
    assert!(
        e.keys().any(|k| k.starts_with("/clearance/")),
        "clearance plots"
    );
}

#[test]
fn a_no_path_recording_holds_the_reachable_sets() {
    let path = model_path("fig2_2arms_nopath.xml");
    let m = load(&path).unwrap();
    let p = plan(&m.scene, &PlanOptions::default(), |_| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("nopath.rrd");
    bfa::record::save(&rrd, &m, &p, None).unwrap();
    let e = decode(&rrd);
    let levels = m.scene.manipulators[0].arms.len() + 1;
    for k in 0..levels {
        assert!(
            e.contains_key(&format!("/reachable/level{k}")),
            "level {k} in {:?}",
            e.keys()
        );
    }
}

#[test]
fn a_cooperative_recording_moves_the_work_piece_at_every_step() {
    let path = model_path("fig10_bar_gap.xml");
    let m = load(&path).unwrap();
    let p = plan(&m.scene, &PlanOptions::default(), |_| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("bar.rrd");
    bfa::record::save(&rrd, &m, &p, None).unwrap();
    let e = decode(&rrd);
    let wp = m.scene.workpiece.as_ref().unwrap();
    assert_eq!(
        e["/workpiece"].len(),
        p.steps.len(),
        "one work-piece pose per step"
    );
    for g in &wp.geoms {
        assert!(
            e.contains_key(&format!("/workpiece/{}", g.name)),
            "{:?}",
            e.keys()
        );
    }
    assert!(e.contains_key("/workpiece/grasps"));
    for man in &m.scene.manipulators {
        assert_eq!(
            e[&format!("/manipulators/{}/arm1", man.name)].len(),
            p.steps.len()
        );
    }
}

/// The eye's position, look target and up axis (in that order) from its blueprint chunk.
fn eye_of(chunk: &Chunk) -> [[f64; 3]; 3] {
    ["position", "look_target", "eye_up"].map(|field| {
        use rerun::external::arrow::array::{Array, FixedSizeListArray, Float32Array};
        let column = (chunk.components().0.values())
            .find(|c| {
                c.descriptor
                    .component
                    .as_str()
                    .ends_with(&format!(":{field}"))
            })
            .unwrap_or_else(|| panic!("no {field} in the eye's chunk"));
        let values = column.list_array.values();
        let fixed = (values.as_any().downcast_ref::<FixedSizeListArray>())
            .expect("a fixed-size list of 3 floats");
        let floats =
            (fixed.values().as_any().downcast_ref::<Float32Array>()).expect("32-bit floats");
        [0, 1, 2].map(|k| f64::from(floats.value(k)))
    })
}

/// A recording opens on bfa's layout (a blueprint holding a 3D view and the clearance plots,
/// side by side, the 3D view's eye framing the workspace from above for a planar model), and
/// its `time` timeline is the plan's times, step by step.
#[test]
fn a_recording_opens_on_its_layout_and_plays_at_the_plans_times() {
    let path = model_path("fig2_4arms.xml");
    let m = load(&path).unwrap();
    let p = plan(&m.scene, &PlanOptions::default(), |_| {}).unwrap();
    let r = validate(&m, &p, &ValidateOptions::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("fig2.rrd");
    bfa::record::save(&rrd, &m, &p, Some(&r)).unwrap();
    let file = std::io::BufReader::new(std::fs::File::open(&rrd).unwrap());
    let (mut blueprint, mut times, mut eye) = (BTreeSet::new(), Vec::new(), None);
    let arm1 = format!("/manipulators/{}/arm1", m.scene.manipulators[0].name);
    for msg in DecoderApp::decode_eager(file).unwrap() {
        if let LogMsg::ArrowMsg(store, arrow) = msg.unwrap() {
            let chunk = Chunk::from_arrow_msg(&arrow).unwrap();
            let entity = chunk.entity_path().to_string();
            if store.is_blueprint() {
                if entity.ends_with("/EyeControls3D") {
                    eye = Some(eye_of(&chunk));
                }
                blueprint.insert(entity.split('/').nth(1).unwrap_or("").to_string());
            } else if entity == arm1
                && let Some(col) = chunk.timelines().get(&"time".into())
            {
                times.extend(col.times_raw().iter().copied());
            }
        }
    }
    for part in ["viewport", "container", "view"] {
        assert!(blueprint.contains(part), "blueprint {blueprint:?}");
    }
    // A planar model: the eye looks straight down at the middle of the grid, +y up, from far
    // enough that the bounds fit.
    let [position, target, up] = eye.expect("the 3D view's eye is set");
    let (o, d) = (p.grid.origin, p.grid.dims);
    let middle = |k: usize| o[k] + 0.5 * (d[k] - 1) as f64 * p.grid.cell;
    for k in 0..2 {
        assert!((target[k] - middle(k)).abs() < 1e-3, "target {target:?}");
        assert!(
            (position[k] - target[k]).abs() < 1e-3,
            "position {position:?}"
        );
    }
    let span = (d[0].max(d[1]) - 1) as f64 * p.grid.cell;
    assert!(
        position[2] - target[2] >= span,
        "{position:?} {target:?}, span {span}"
    );
    assert_eq!(up, [0.0, 1.0, 0.0]);
    let want: Vec<i64> = (p.steps.iter())
        .map(|s| (s.t.expect("timed") * 1e9).round() as i64)
        .collect();
    assert_eq!(times.len(), want.len());
    for (a, b) in times.iter().zip(&want) {
        assert!((a - b).abs() <= 1, "time {a} ns, plan {b} ns");
    }
}
