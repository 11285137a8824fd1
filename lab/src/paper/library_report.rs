//! `bench library`'s report: the grid of final scenes and the table.
use super::library::{ComboResult, FailureCase, Run, GOAL_DEG};
use crate::daemon::ControllerKind;
use plotters::style::RGBColor;
use std::path::Path;

/// The grid's colours: the start in grey, the loops' final scenes.
const START: RGBColor = RGBColor(150, 150, 150);
const OPEN: RGBColor = RGBColor(214, 39, 40);
const CLOSED: RGBColor = RGBColor(31, 119, 180);

/// Each episode's ground truth at five instants, the last the final scene;
/// and `grid.png`/`.svg`: every combination's start and its loops' final
/// scenes, one row per object.
pub fn write_scenes(dir: &Path, results: &[ComboResult]) -> anyhow::Result<()> {
    use crate::report::scene;
    let mut cells = Vec::new();
    for r in results {
        let title = r.combo.name();
        let Some(sc) = &r.scenario else {
            cells.push(scene::Cell {
                title,
                scene: Err(if r.start_tool_deg.is_none() {
                    "no plan: no tool angle holds it".into()
                } else {
                    "no plan: infeasible".into()
                }),
            });
            continue;
        };
        let mut poses = Vec::new();
        for e in &r.episodes {
            let d = dir
                .join(format!(
                    "{}-{}-{}",
                    r.combo.object, r.combo.tool, r.combo.surface
                ))
                .join(e.summary.controller.name());
            std::fs::create_dir_all(&d)?;
            scene::write(&d, sc, &scene::truth_poses(sc, &e.truth))?;
            if let (Some(first), Some(last)) = (e.truth.first(), e.truth.last()) {
                if poses.is_empty() {
                    poses.push((START, scene::truth_pose(sc, first, "start".into())));
                }
                let verdict = if e.summary.success { "ok" } else { "FAIL" };
                let label = format!(
                    "{} {verdict} {:.1}°",
                    e.summary.controller.name(),
                    last.theta_o.to_degrees()
                );
                let colour = match e.summary.controller {
                    ControllerKind::Open => OPEN,
                    ControllerKind::Closed => CLOSED,
                };
                poses.push((colour, scene::truth_pose(sc, last, label)));
            }
        }
        cells.push(scene::Cell {
            title,
            scene: Ok((sc, poses)),
        });
    }
    let per_object = results.first().map_or(1, |f| {
        results
            .iter()
            .take_while(|r| r.combo.object == f.combo.object)
            .count()
    });
    scene::write_grid(
        dir,
        "grid",
        &format!(
            "The final scenes at a {GOAL_DEG}° goal on the rapier2d plant, one row per object"
        ),
        per_object,
        &cells,
    )
}

/// The sweep as a table on stdout.
pub fn print_table(results: &[ComboResult]) {
    let mark = |r: &Option<Run>| match r {
        None => "-".to_owned(),
        Some(r) if r.success => format!("ok {:.1}°", r.final_theta_o_deg),
        Some(r) => format!("FAIL {:.1}°", r.final_theta_o_deg),
    };
    println!(
        "R1's task at a {GOAL_DEG}° goal on the rapier2d plant, no disturbance ({} combinations).",
        results.len()
    );
    println!(
        "{:<34} {:<14} {:>6} {:<6} {:<11} {:<11} case",
        "object/tool/surface", "pivots", "tool°", "plan", "open", "closed"
    );
    for r in results {
        let pivots = r
            .pivots
            .iter()
            .map(usize::to_string)
            .collect::<Vec<_>>()
            .join("→");
        let hand = r
            .hand_overs_deg
            .iter()
            .map(|d| format!("{d:.1}°"))
            .collect::<Vec<_>>()
            .join(",");
        let case = match r.case() {
            None => String::new(),
            Some(c) => {
                let why = if r.planned {
                    [&r.open, &r.closed]
                        .into_iter()
                        .flatten()
                        .find_map(|x| x.failure.clone())
                        .unwrap_or_default()
                } else {
                    r.reason.clone().unwrap_or_default()
                };
                format!("{}: {why}", case_name(c))
            }
        };
        println!(
            "{:<34} {:<14} {:>6} {:<6} {:<11} {:<11} {case}",
            r.combo.name(),
            if hand.is_empty() {
                pivots
            } else {
                format!("{pivots} @{hand}")
            },
            r.start_tool_deg.map_or("-".into(), |d| format!("{d:.1}")),
            if r.planned { "yes" } else { "no" },
            mark(&r.open),
            mark(&r.closed),
        );
    }
    let keys: [(&str, Key); 3] = [
        ("object", |r| &r.combo.object),
        ("tool", |r| &r.combo.tool),
        ("surface", |r| &r.combo.surface),
    ];
    for (what, key) in keys {
        println!(
            "\nper {what} (combinations planned / open loop ok / closed loop ok; failure cases):"
        );
        let mut names: Vec<&str> = Vec::new();
        for r in results {
            if !names.contains(&key(r)) {
                names.push(key(r));
            }
        }
        for name in names {
            let rows: Vec<&ComboResult> = results.iter().filter(|r| key(r) == name).collect();
            println!("{:<14} {}", name, totals(&rows));
        }
    }
    println!(
        "{:<14} {}",
        "all",
        totals(&results.iter().collect::<Vec<_>>())
    );
}

/// The name a summary groups a combination by.
type Key = fn(&ComboResult) -> &str;

/// "planned k/n, open k/n, closed k/n; case × count, …" over `rows`.
fn totals(rows: &[&ComboResult]) -> String {
    let ok = |f: fn(&ComboResult) -> &Option<Run>| {
        rows.iter()
            .filter(|r| f(r).as_ref().is_some_and(|x| x.success))
            .count()
    };
    let mut cases: Vec<(String, usize)> = Vec::new();
    for c in rows.iter().filter_map(|r| r.case()) {
        let name = case_name(c);
        match cases.iter_mut().find(|(n, _)| *n == name) {
            Some((_, k)) => *k += 1,
            None => cases.push((name, 1)),
        }
    }
    let cases = cases
        .iter()
        .map(|(n, k)| format!("{n} × {k}"))
        .collect::<Vec<_>>()
        .join(", ");
    format!(
        "planned {:>3}/{n}  open {:>3}/{n}  closed {:>3}/{n}  {cases}",
        rows.iter().filter(|r| r.planned).count(),
        ok(|r| &r.open),
        ok(|r| &r.closed),
        n = rows.len()
    )
}

/// A failure case's name as the JSON writes it.
fn case_name(c: FailureCase) -> String {
    serde_json::to_value(c)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_default()
}
