//! The paper's estimator figure (θ_O estimation error over time, mean and
//! 95 % confidence band over the trials) and Fig. mpc_result (θ_O and θ_G
//! under disturbance 2, reference and the trials' mean), as PNG, SVG and the
//! CSV behind them.
use super::cells::{Cell, Group, Kind};
use super::{run_trial, Protocol};
use crate::daemon::{ControllerKind, EpisodeResult, Planner};
use crate::model::Scenario;
use crate::report::{chart, Band, Mark, Plot, Series};
use crate::stats::mean_ci95;
use std::path::{Path, PathBuf};

/// The figure's three experiments: (a) open loop, no disturbance; (b) open
/// loop, a contact at knot 40; (c) closed loop, contacts at knots 40 and 150.
pub fn experiments() -> [(&'static str, ControllerKind, Cell); 3] {
    let cell = |key, knots: Vec<usize>| Cell {
        group: Group::Harder,
        key,
        kind: Kind::Contacts(knots),
        paper: None,
        label: key,
    };
    [
        (
            "(a) open loop, no disturbance",
            ControllerKind::Open,
            cell("none", vec![]),
        ),
        (
            "(b) open loop, contact at knot 40",
            ControllerKind::Open,
            cell("40", vec![40]),
        ),
        (
            "(c) closed loop, contacts at knots 40 and 150",
            ControllerKind::Closed,
            cell("40+150", vec![40, 150]),
        ),
    ]
}

/// Per step (aligned by index: a lockstep robot's steps fall at the same
/// times): the time and the mean and 95 % half-width of `f` over `runs`.
fn mean_band(
    runs: &[EpisodeResult],
    f: impl Fn(&crate::daemon::StepLog) -> f64,
) -> Vec<(f64, f64, f64)> {
    let steps = runs.iter().map(|r| r.log.len()).min().unwrap_or(0);
    (0..steps)
        .map(|i| {
            let v: Vec<f64> = runs
                .iter()
                .map(|r| f(&r.log[i]))
                .filter(|x| x.is_finite())
                .collect();
            let (m, h) = mean_ci95(&v);
            (runs[0].log[i].t, m, h)
        })
        .collect()
}

fn line(name: &'static str, mb: &[(f64, f64, f64)]) -> Series {
    Series {
        name,
        points: mb.iter().map(|&(t, m, _)| (t, m)).collect(),
    }
}

fn band(name: &'static str, mb: &[(f64, f64, f64)]) -> Band {
    Band {
        name,
        points: mb.iter().map(|&(t, m, h)| (t, m - h, m + h)).collect(),
    }
}

/// One experiment's episodes, its trials' broken contacts (which, when),
/// its unexpected contacts.
struct Set {
    name: &'static str,
    runs: Vec<EpisodeResult>,
    breaks: Vec<(&'static str, f64)>,
    contacts: Vec<Mark>,
}

impl Set {
    /// The disturbances, then a mark per contact that broke in some trial,
    /// at the median of its times.
    fn marks(&self) -> Vec<Mark> {
        let mut marks = self.contacts.clone();
        for (contact, what) in [("B", "B lost"), ("A", "A slid or lifted")] {
            let t: Vec<f64> = self
                .breaks
                .iter()
                .filter(|b| b.0 == contact)
                .map(|b| b.1)
                .collect();
            if !t.is_empty() {
                marks.push(Mark {
                    name: format!("{what} (median of {})", t.len()),
                    x: crate::stats::median(&t),
                });
            }
        }
        marks
    }

    /// Where its charts' y-axis stops spanning the data: the first broken
    /// contact. After it the estimate diverges and the object may be
    /// knocked over, and a band of hundreds of degrees would flatten the
    /// rest.
    fn first_break(&self) -> Option<f64> {
        self.breaks.iter().map(|b| b.1).min_by(f64::total_cmp)
    }
}

/// The y-axis label: says when the axis leaves out what came after a break.
fn y_label(first_break: Option<f64>) -> &'static str {
    match first_break {
        Some(_) => "degrees (axis: before the first broken contact)",
        None => "degrees",
    }
}

/// A mark at the start of each of `cell`'s contacts.
fn contact_marks(cell: &Cell, dt: f64) -> Vec<Mark> {
    match &cell.kind {
        Kind::Contacts(knots) => knots
            .iter()
            .map(|&k| Mark {
                name: format!("contact (knot {k})"),
                x: k as f64 * dt,
            })
            .collect(),
        _ => vec![],
    }
}

/// Runs the figures' episodes (`trials` each) and writes `estimator_error`
/// and `mpc_result` (PNG, SVG, CSV) into `dir`; returns the files written.
pub fn write(
    dir: &Path,
    trials: usize,
    r1: &Scenario,
    p: &Protocol,
    planner: &mut (dyn Planner + Send),
    progress: &mut dyn FnMut(usize, usize, &str),
) -> anyhow::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let total = 3 * trials;
    let mut sets: Vec<Set> = Vec::new();
    for (n, (name, controller, cell)) in experiments().into_iter().enumerate() {
        let mut runs = Vec::new();
        let mut breaks = Vec::new();
        for i in 0..trials {
            let o = run_trial(&cell, i, controller, r1, p, planner);
            if let Some(f) = &o.failure {
                breaks.extend(f.contact.zip(f.t));
            }
            runs.extend(o.episode);
            progress(
                n * trials + i + 1,
                total,
                &format!("figure {name} trial {}", i + 1),
            );
        }
        anyhow::ensure!(!runs.is_empty(), "figure {name}: no episode ran");
        sets.push(Set {
            name,
            runs,
            breaks,
            contacts: contact_marks(&cell, r1.dt),
        });
    }
    let err_deg = |l: &crate::daemon::StepLog| (l.theta_o_est - l.theta_o_true).to_degrees();
    let bands: Vec<Vec<(f64, f64, f64)>> = sets
        .iter()
        .map(|set| mean_band(&set.runs, err_deg))
        .collect();
    let mut files = Vec::new();
    // The estimator figure: one chart per experiment, as in the paper.
    let mut csv = String::from("experiment,t,mean_deg,ci95_deg,trials\n");
    for ((set, mb), stem) in sets.iter().zip(&bands).zip([
        "estimator_error_a",
        "estimator_error_b",
        "estimator_error_c",
    ]) {
        for &(t, m, h) in mb {
            csv += &format!("{stem},{t},{m},{h},{}\n", set.runs.len());
        }
        let first_break = set.first_break();
        let plot = Plot {
            series: &[line("mean", mb)],
            bands: &[band("95 % confidence", mb)],
            marks: &set.marks(),
            y_from_before: first_break,
        };
        chart(
            dir,
            stem,
            &format!("θ_O estimation error: {}", set.name),
            y_label(first_break),
            &plot,
        )?;
        files.extend(["png", "svg"].map(|e| dir.join(format!("{stem}.{e}"))));
    }
    let path = dir.join("estimator_error.csv");
    std::fs::write(&path, csv)?;
    files.push(path);
    // Fig. mpc_result: the closed loop under both contacts.
    let set = &sets[2];
    let (runs, marks, first_break) = (&set.runs, set.marks(), set.first_break());
    let (plan, _) = planner.plan(r1)?;
    let o = mean_band(runs, |l| l.theta_o_true.to_degrees());
    let g = mean_band(runs, |l| l.theta_g_cmd.to_degrees());
    let o_ref: Vec<(f64, f64)> = runs[0]
        .log
        .iter()
        .map(|l| (l.t, l.theta_o_ref.to_degrees()))
        .collect();
    let g_ref: Vec<(f64, f64)> = (0..plan.knots())
        .map(|k| (k as f64 * r1.dt, plan.theta_g[k].to_degrees()))
        .collect();
    let mut csv = String::from(
        "t,theta_o_ref_deg,theta_o_mean_deg,theta_o_ci95_deg,theta_g_mean_deg,theta_g_ci95_deg\n",
    );
    for (i, (&(t, om, oh), &(_, gm, gh))) in o.iter().zip(&g).enumerate() {
        csv += &format!(
            "{t},{},{om},{oh},{gm},{gh}\n",
            o_ref.get(i).map_or(f64::NAN, |r| r.1)
        );
    }
    for (stem, title, mean, reference) in [
        (
            "mpc_result_theta_o",
            "θ_O under disturbance 2 (closed loop)",
            &o,
            Series {
                name: "reference (plan)",
                points: o_ref.clone(),
            },
        ),
        (
            "mpc_result_theta_g",
            "θ_G under disturbance 2 (closed loop)",
            &g,
            Series {
                name: "plan",
                points: g_ref.clone(),
            },
        ),
    ] {
        let plot = Plot {
            series: &[reference, line("mean of the trials", mean)],
            bands: &[band("95 % confidence", mean)],
            marks: &marks,
            y_from_before: first_break,
        };
        chart(dir, stem, title, y_label(first_break), &plot)?;
        files.extend(["png", "svg"].map(|e| dir.join(format!("{stem}.{e}"))));
    }
    let path = dir.join("mpc_result.csv");
    std::fs::write(&path, csv)?;
    files.push(path);
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(breaks: Vec<(&'static str, f64)>) -> Set {
        Set {
            name: "x",
            runs: vec![],
            breaks,
            contacts: vec![Mark {
                name: "contact (knot 40)".into(),
                x: 4.0,
            }],
        }
    }

    #[test]
    fn every_broken_contact_is_marked_at_its_median_time() {
        let s = set(vec![("B", 4.5), ("A", 15.3), ("B", 6.0), ("B", 5.5)]);
        let marks: Vec<(String, f64)> = s.marks().into_iter().map(|m| (m.name, m.x)).collect();
        assert_eq!(
            marks,
            [
                ("contact (knot 40)".to_string(), 4.0),
                ("B lost (median of 3)".to_string(), 5.5),
                ("A slid or lifted (median of 1)".to_string(), 15.3),
            ]
        );
        assert_eq!(set(vec![]).marks().len(), 1);
    }

    #[test]
    fn the_axis_stops_at_the_first_broken_contact() {
        let first = set(vec![("A", 15.3), ("B", 4.5)]).first_break();
        assert_eq!(first, Some(4.5));
        assert_eq!(set(vec![]).first_break(), None);
        assert_eq!(
            y_label(first),
            "degrees (axis: before the first broken contact)"
        );
        assert_eq!(y_label(None), "degrees");
    }
}
