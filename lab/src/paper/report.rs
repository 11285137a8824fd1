//! `bench paper`'s report: the JSON (the cells by group, the figures, the
//! protocol) and the tables.
use super::{CellResult, Group, Protocol};
use crate::daemon::{ControllerConfig, ControllerKind, Preset};
use crate::model::Scenario;
use serde_json::{json, Map, Value};
use std::path::PathBuf;

/// `{"disturbance1": {"5": cell, …}, "disturbance2": …, "mass": …,
/// "harder": …, "figures": [paths], "protocol": …}`.
pub fn output(
    results: &[CellResult],
    figures: &[PathBuf],
    trials: usize,
    protocol: &Protocol,
    r1: &Scenario,
) -> Value {
    let control = &protocol.control;
    let (plant_kg, knot_s) = (r1.object.mass, r1.dt);
    let mut top = Map::new();
    for r in results {
        let group = top
            .entry(r.cell.group.json_key())
            .or_insert_with(|| Value::Object(Map::new()));
        if let Value::Object(g) = group {
            g.insert(r.cell.key.to_owned(), json!(r));
        }
    }
    top.insert("figures".into(), json!(figures));
    top.insert(
        "protocol".into(),
        json!({
            "trials": trials,
            "plant": protocol.plant.name(),
            "seed": protocol.seed,
            "knot_s": knot_s,
            "preset": preset_name(control),
            "mpc_grasp_weight": control.mpc.grasp_weight,
            "mpc_nearest": control.mpc.nearest,
            "lead_force": control.command.lead_force,
            "mpc_integral": control.command.integral,
            "lead_knots": control.command.lead_knots,
            "estimate_mass": control.estimator.mass,
            "force_rate_n_per_s": control.command.force_rate,
            "contact": {
                "force_n": protocol.contact_force,
                "point_object_frame_m": super::trial::CONTACT_POINT,
                "direction": "+x (towards the tool)",
                "duration_s": super::trial::CONTACT_DURATION,
            },
            "table2_planner": {
                "f_max_n": super::trial::MASS_F_MAX,
                "mu_c": super::trial::MASS_MU_C,
                "plant_mass_kg": plant_kg,
            },
            "randomized": super::trial::RANDOMIZED,
        }),
    );
    Value::Object(top)
}

/// One "k/n" or "N/A".
fn frac(k: Option<u32>, n: usize) -> String {
    k.map_or("N/A".into(), |k| format!("{k}/{n}"))
}

/// The preset `control` equals, or "custom".
fn preset_name(control: &ControllerConfig) -> &'static str {
    Preset::of(control).map_or("custom", Preset::name)
}

/// Tables I and II and the harder cells on stdout, the failures after.
pub fn print_tables(results: &[CellResult], trials: usize, protocol: &Protocol, r1: &Scenario) {
    let c = &protocol.control;
    let plant_kg = r1.object.mass;
    let mass_title = format!(
        "Table II: believed mass (plant {:.0} g; planner F_max {:.0} N, μ_C {:.1})",
        plant_kg * 1e3,
        super::trial::MASS_F_MAX,
        super::trial::MASS_MU_C
    );
    println!(
        "Plant: {}. Successes over {} trials (paper's over 5 in brackets), {} s per knot (the paper's: 1 s). A failure is the paper's, a broken contact (B lost, A sliding or lifted off the table), or, besides the paper's, θ_O ending more than 2° from the goal.",
        protocol.plant, trials, r1.dt
    );
    let on = |b: bool| if b { "on" } else { "off" };
    println!(
        "Controller: preset {}; MPC grasp weight {}, a step from the nearest holdable state when x̂ does not hold {}, the lead knot's force commanded {}, integral gain {}, a lead of {} knots, the mass estimated from the robot's wrench {} (the force's rise before it {} N/s){}.",
        preset_name(c),
        c.mpc.grasp_weight,
        on(c.mpc.nearest),
        on(c.command.lead_force),
        c.command.integral,
        c.command.lead_knots,
        on(c.estimator.mass),
        c.command.force_rate,
        if *c == ControllerConfig::paper() { " (the paper's MPC)" } else { "" }
    );
    for (title, groups) in [
        (
            "Table I: disturbances",
            &[Group::Disturbance1, Group::Disturbance2][..],
        ),
        (mass_title.as_str(), &[Group::Mass][..]),
        ("Harder cells (not in the paper)", &[Group::Harder][..]),
    ] {
        let row: Vec<&CellResult> = results
            .iter()
            .filter(|r| groups.contains(&r.cell.group))
            .collect();
        if row.is_empty() {
            continue;
        }
        println!("\n{title}");
        print!("{:<12}", "");
        for r in &row {
            print!(" {:>22}", r.cell.label);
        }
        println!();
        for c in [ControllerKind::Open, ControllerKind::Closed] {
            let name = match c {
                ControllerKind::Open => "open loop",
                ControllerKind::Closed => "closed loop",
            };
            print!("{name:<12}");
            for r in &row {
                let p = r
                    .cell
                    .paper
                    .map_or(String::new(), |p| format!(" [{}]", frac(p.wins(c), 5)));
                print!(" {:>22}", format!("{}/{}{p}", r.wins(c), r.trials));
            }
            println!();
        }
    }
    let failures: Vec<_> = results
        .iter()
        .flat_map(|r| r.failures.iter().map(move |f| (r, f)))
        .collect();
    if !failures.is_empty() {
        println!("\nFailures:");
        for (r, f) in failures {
            print!(
                "  {} trial {} {:?}: {}",
                r.cell.id(),
                f.trial,
                f.controller,
                f.why
            );
            match f.kind {
                "goal" => println!(),
                _ => println!(" (θ_O ended at {:.2}°)", f.final_theta_o_deg),
            }
        }
    }
}
