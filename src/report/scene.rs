//! A picture of object, tool and gripper at a few instants (of a plan, or
//! of a simulated episode).
use super::chart::{draw_err, register_font};
use crate::model::geometry::{add, rot_c, sub};
use crate::model::transcription::kinematics;
use crate::model::{Scenario, Trajectory};
use crate::sim::Truth;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// One picture's bodies: the object's angle, the tool from S to its tip,
/// and the gripper's angle.
pub struct Pose {
    pub label: String,
    pub theta_o: f64,
    pub p_s: [f64; 2],
    pub tip: [f64; 2],
    pub theta_g: f64,
}

/// Five knots of a trajectory, from the kinematics.
pub fn plan_poses(sc: &Scenario, t: &Trajectory) -> Vec<Pose> {
    let n = t.knots();
    (0..5)
        .map(|i| i * (n - 1) / 4)
        .map(|k| {
            let p = kinematics(sc, t.state(k));
            Pose {
                label: format!("knot {k}: θ_O {:.1}°", t.theta_o[k].to_degrees()),
                theta_o: t.theta_o[k],
                p_s: p.p_s,
                tip: p.p_b,
                theta_g: t.theta_g[k],
            }
        })
        .collect()
}

/// Five instants of a simulated episode, from its ground truth.
pub fn truth_poses(sc: &Scenario, truth: &[Truth]) -> Vec<Pose> {
    if truth.is_empty() {
        return Vec::new();
    }
    (0..5)
        .map(|i| &truth[i * (truth.len() - 1) / 4])
        .map(|s| Pose {
            label: format!("t = {:.1} s: θ_O {:.1}°", s.t, s.theta_o.to_degrees()),
            theta_o: s.theta_o,
            p_s: s.p_s,
            tip: add(s.p_s, rot_c(s.theta_t, sc.tool.tip)),
            theta_g: s.theta_g,
        })
        .collect()
}

/// Writes `scene.png` and `scene.svg`.
pub fn write(dir: &Path, sc: &Scenario, poses: &[Pose]) -> anyhow::Result<()> {
    register_font()?;
    let png = dir.join("scene.png");
    let svg = dir.join("scene.svg");
    draw(
        BitMapBackend::new(&png, (800, 640)).into_drawing_area(),
        sc,
        poses,
    )?;
    draw(
        SVGBackend::new(&svg, (800, 640)).into_drawing_area(),
        sc,
        poses,
    )?;
    Ok(())
}

/// The object's polygon in W at angle θ_O (rotated about the pivot A).
fn object_outline(sc: &Scenario, th_o: f64) -> Vec<(f64, f64)> {
    let a = sc.object.polygon[sc.object.pivot];
    let mut pts: Vec<(f64, f64)> = sc
        .object
        .polygon
        .iter()
        .map(|&v| {
            let p = add(sc.object.p_a, rot_c(th_o, sub(v, a)));
            (p[0], p[1])
        })
        .collect();
    pts.push(pts[0]);
    pts
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    sc: &Scenario,
    poses: &[Pose],
) -> anyhow::Result<()> {
    root.fill(&WHITE).map_err(draw_err)?;
    // Frame every body of every pose.
    let mut xs = vec![sc.object.p_a[0]];
    let mut ys = vec![sc.object.p_a[1]];
    for p in poses {
        for (x, y) in object_outline(sc, p.theta_o) {
            xs.push(x);
            ys.push(y);
        }
        xs.push(p.p_s[0]);
        ys.push(p.p_s[1]);
    }
    let (x0, x1) = xs
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    let (y0, y1) = ys
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    let span = (x1 - x0).max(y1 - y0) * 1.15;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{}: object, tool and gripper", sc.name),
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(50)
        .build_cartesian_2d(
            cx - span * 0.625..cx + span * 0.625,
            cy - span / 2.0..cy + span / 2.0,
        )
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .draw()
        .map_err(draw_err)?;
    let table_y = sc.object.p_a[1];
    chart
        .draw_series(LineSeries::new(
            vec![(cx - span, table_y), (cx + span, table_y)],
            BLACK.stroke_width(2),
        ))
        .map_err(draw_err)?;
    for (i, p) in poses.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(
                object_outline(sc, p.theta_o),
                color.stroke_width(2),
            ))
            .map_err(draw_err)?
            .label(p.label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
        chart
            .draw_series(LineSeries::new(
                vec![(p.p_s[0], p.p_s[1]), (p.tip[0], p.tip[1])],
                color.stroke_width(4),
            ))
            .map_err(draw_err)?;
        // The gripper: a square at S, turned by θ_G.
        let half = 0.008;
        let corners: Vec<(f64, f64)> = [
            [-half, -half],
            [half, -half],
            [half, half],
            [-half, half],
            [-half, -half],
        ]
        .iter()
        .map(|&c| {
            let q = add(p.p_s, rot_c(p.theta_g, c));
            (q[0], q[1])
        })
        .collect();
        chart
            .draw_series(LineSeries::new(corners, color.stroke_width(2)))
            .map_err(draw_err)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(draw_err)?;
    root.present().map_err(draw_err)?;
    Ok(())
}
