//! A picture of object, tool and gripper at a few knots.
use super::chart::{draw_err, register_font};
use crate::model::geometry::{add, rot_c, sub};
use crate::model::transcription::kinematics;
use crate::model::{Scenario, Trajectory};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Writes `scene.png` and `scene.svg`.
pub fn write(dir: &Path, sc: &Scenario, t: &Trajectory) -> anyhow::Result<()> {
    register_font()?;
    let png = dir.join("scene.png");
    let svg = dir.join("scene.svg");
    draw(
        BitMapBackend::new(&png, (800, 640)).into_drawing_area(),
        sc,
        t,
    )?;
    draw(SVGBackend::new(&svg, (800, 640)).into_drawing_area(), sc, t)?;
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
    t: &Trajectory,
) -> anyhow::Result<()> {
    root.fill(&WHITE).map_err(draw_err)?;
    let n = t.knots();
    let picks: Vec<usize> = (0..5).map(|i| i * (n - 1) / 4).collect();
    // Frame every body at every picked knot.
    let mut xs = vec![sc.object.p_a[0]];
    let mut ys = vec![sc.object.p_a[1]];
    for &k in &picks {
        for (x, y) in object_outline(sc, t.theta_o[k]) {
            xs.push(x);
            ys.push(y);
        }
        let p = kinematics(sc, t.state(k));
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
            format!("{}: object, tool and gripper at 5 knots", sc.name),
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
    for (i, &k) in picks.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let p = kinematics(sc, t.state(k));
        chart
            .draw_series(LineSeries::new(
                object_outline(sc, t.theta_o[k]),
                color.stroke_width(2),
            ))
            .map_err(draw_err)?
            .label(format!("knot {k}: θ_O {:.1}°", t.theta_o[k].to_degrees()))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
        chart
            .draw_series(LineSeries::new(
                vec![(p.p_s[0], p.p_s[1]), (p.p_b[0], p.p_b[1])],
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
            let q = add(p.p_s, rot_c(t.theta_g[k], c));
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
