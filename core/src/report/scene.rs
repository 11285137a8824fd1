//! A picture of object, tool and gripper at a few instants (of a plan, or
//! of a simulated episode), and a grid of such pictures, one per
//! combination of a sweep.
use super::chart::{draw_err, register_font};
use crate::model::geometry::{add, rot_c, sub};
use crate::model::pivots::segment_at;
use crate::model::transcription::kinematics;
use crate::model::{Scenario, Trajectory};
use crate::sim::Truth;
use plotters::coord::types::RangedCoordf64;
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
        .map(|s| {
            truth_pose(
                sc,
                s,
                format!("t = {:.1} s: θ_O {:.1}°", s.t, s.theta_o.to_degrees()),
            )
        })
        .collect()
}

/// One instant of an episode's ground truth.
pub fn truth_pose(sc: &Scenario, s: &Truth, label: String) -> Pose {
    Pose {
        label,
        theta_o: s.theta_o,
        p_s: s.p_s,
        tip: add(s.p_s, rot_c(s.theta_t, sc.tool.tip)),
        theta_g: s.theta_g,
    }
}

/// Writes `scene.png` and `scene.svg`.
pub fn write(dir: &Path, sc: &Scenario, poses: &[Pose]) -> anyhow::Result<()> {
    register_font()?;
    let poses: Vec<(RGBAColor, &Pose)> = poses
        .iter()
        .enumerate()
        .map(|(i, p)| (Palette99::pick(i).to_rgba(), p))
        .collect();
    let caption = format!("{}: object, tool and gripper", sc.name);
    let png = dir.join("scene.png");
    let root = BitMapBackend::new(&png, (800, 640)).into_drawing_area();
    draw(&root, sc, &poses, &caption, Style::FULL)?;
    root.present().map_err(draw_err)?;
    let svg = dir.join("scene.svg");
    let root = SVGBackend::new(&svg, (800, 640)).into_drawing_area();
    draw(&root, sc, &poses, &caption, Style::FULL)?;
    root.present().map_err(draw_err)?;
    Ok(())
}

/// Poses to draw, each in its colour.
pub type Coloured = Vec<(RGBColor, Pose)>;

/// One picture of a grid: a title, and its scenario with the poses to
/// draw, or none with the text that says why.
pub struct Cell<'a> {
    pub title: String,
    pub scene: Result<(&'a Scenario, Coloured), String>,
}

/// Writes `dir/stem.png` and `dir/stem.svg`: the cells in rows of `cols`,
/// under `caption`.
pub fn write_grid(
    dir: &Path,
    stem: &str,
    caption: &str,
    cols: usize,
    cells: &[Cell],
) -> anyhow::Result<()> {
    register_font()?;
    let cols = cols.clamp(1, cells.len().max(1));
    let rows = cells.len().div_ceil(cols).max(1);
    let size = ((cols * 220).max(900) as u32, (rows * 220 + 40) as u32);
    let png = dir.join(format!("{stem}.png"));
    let svg = dir.join(format!("{stem}.svg"));
    let root = BitMapBackend::new(&png, size).into_drawing_area();
    grid(&root, caption, rows, cols, cells)?;
    root.present().map_err(draw_err)?;
    let root = SVGBackend::new(&svg, size).into_drawing_area();
    grid(&root, caption, rows, cols, cells)?;
    root.present().map_err(draw_err)?;
    Ok(())
}

fn grid<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    caption: &str,
    rows: usize,
    cols: usize,
    cells: &[Cell],
) -> anyhow::Result<()> {
    root.fill(&WHITE).map_err(draw_err)?;
    let (top, body) = root.split_vertically(40);
    top.titled(caption, ("sans-serif", 22)).map_err(draw_err)?;
    for (area, cell) in body.split_evenly((rows, cols)).iter().zip(cells) {
        match &cell.scene {
            Ok((sc, poses)) => {
                let poses: Vec<(RGBAColor, &Pose)> =
                    poses.iter().map(|(c, p)| (c.to_rgba(), p)).collect();
                draw(area, sc, &poses, &cell.title, Style::CELL)?;
            }
            Err(why) => {
                let area = area
                    .titled(&cell.title, ("sans-serif", 13))
                    .map_err(draw_err)?;
                area.draw(&Text::new(why.clone(), (8, 30), ("sans-serif", 12)))
                    .map_err(draw_err)?;
            }
        }
    }
    Ok(())
}

/// How much a picture shows: axes and a legend, or only the bodies and the
/// labels in a corner.
#[derive(Clone, Copy)]
struct Style {
    caption_px: u32,
    axes: bool,
    legend_px: u32,
}

impl Style {
    const FULL: Self = Self {
        caption_px: 20,
        axes: true,
        legend_px: 14,
    };
    const CELL: Self = Self {
        caption_px: 13,
        axes: false,
        legend_px: 11,
    };
}

/// The object's polygon in W at angle θ_O: rotated about the pivot of the
/// segment θ_O is on, which rests at that segment's p_A.
fn object_outline(sc: &Scenario, th_o: f64) -> Vec<(f64, f64)> {
    let pivot = sc.pivots()[segment_at(sc.pivots(), th_o)];
    let a = sc.object.polygon[pivot.vertex];
    let mut pts: Vec<(f64, f64)> = sc
        .object
        .polygon
        .iter()
        .map(|&v| {
            let p = add(pivot.p_a, rot_c(th_o, sub(v, a)));
            (p[0], p[1])
        })
        .collect();
    pts.push(pts[0]);
    pts
}

/// A square view (centre and side) that frames every body of every pose.
fn frame(sc: &Scenario, poses: &[(RGBAColor, &Pose)]) -> (f64, f64, f64) {
    let mut pts = vec![(sc.object.p_a[0], sc.object.p_a[1])];
    for (_, p) in poses {
        pts.extend(object_outline(sc, p.theta_o));
        pts.push((p.p_s[0], p.p_s[1]));
        pts.push((p.tip[0], p.tip[1]));
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (x, y) in pts
        .into_iter()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
    {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    let span = ((x1 - x0).max(y1 - y0) * 1.15).max(1e-3);
    ((x0 + x1) / 2.0, (y0 + y1) / 2.0, span)
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sc: &Scenario,
    poses: &[(RGBAColor, &Pose)],
    caption: &str,
    style: Style,
) -> anyhow::Result<()> {
    let root = if style.axes {
        root.fill(&WHITE).map_err(draw_err)?;
        root.clone()
    } else {
        // The labels in a strip under the picture, one colour each.
        let (chart, strip) = root.split_vertically(root.dim_in_pixel().1.saturating_sub(44));
        for (row, (c, p)) in poses.iter().enumerate() {
            strip
                .draw(&Text::new(
                    p.label.clone(),
                    (8, 2 + 14 * row as i32),
                    ("sans-serif", style.legend_px).into_font().color(c),
                ))
                .map_err(draw_err)?;
        }
        chart
    };
    let root = &root;
    let (cx, cy, span) = frame(sc, poses);
    let (label_x, label_y) = if style.axes { (36, 50) } else { (0, 0) };
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", style.caption_px))
        .margin(if style.axes { 12 } else { 4 })
        .x_label_area_size(label_x)
        .y_label_area_size(label_y)
        .build_cartesian_2d(
            cx - span * 0.625..cx + span * 0.625,
            cy - span / 2.0..cy + span / 2.0,
        )
        .map_err(draw_err)?;
    if style.axes {
        chart
            .configure_mesh()
            .x_desc("x (m)")
            .y_desc("y (m)")
            .draw()
            .map_err(draw_err)?;
    } else {
        chart
            .plotting_area()
            .fill(&RGBColor(250, 250, 250))
            .map_err(draw_err)?;
    }
    bodies(&mut chart, sc, poses, cx, span)?;
    if !style.axes {
        return Ok(());
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(("sans-serif", style.legend_px))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(draw_err)?;
    Ok(())
}

/// The table, and each pose's object, tool and gripper in its colour.
fn bodies<DB: DrawingBackend>(
    chart: &mut ChartContext<DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    sc: &Scenario,
    poses: &[(RGBAColor, &Pose)],
    cx: f64,
    span: f64,
) -> anyhow::Result<()> {
    let table_y = sc.object.p_a[1];
    chart
        .draw_series(LineSeries::new(
            vec![(cx - span, table_y), (cx + span, table_y)],
            BLACK.stroke_width(2),
        ))
        .map_err(draw_err)?;
    for &(color, p) in poses {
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
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::object_outline;
    use crate::model::Scenario;

    #[test]
    fn past_its_hand_over_the_peg_is_drawn_resting_on_its_head_corner() {
        let sc = Scenario::r1()
            .and_then(|s| s.with_goal_deg(15.0))
            .and_then(|s| s.with_parts(Some("peg"), None, None))
            .unwrap();
        // Vertex 6 (-0.03, 0.004) from A meets the table at atan(0.004/0.03)
        // = 7.59°, hypot(0.03, 0.004) left of A; at 12° it is the pivot: it
        // stays there and every vertex is on or above the table (y = 0).
        let at = |deg: f64| object_outline(&sc, deg.to_radians());
        let d = 0.03f64.hypot(0.004);
        let p6 = at(12.0)[6];
        assert!((p6.0 - (sc.object.p_a[0] - d)).abs() < 1e-12 && p6.1.abs() < 1e-12);
        assert!(at(12.0).iter().all(|p| p.1 > -1e-12), "{:?}", at(12.0));
        // Before it, A is the pivot and stays at p_A.
        let a = at(5.0)[sc.object.pivot];
        assert!((a.0 - sc.object.p_a[0]).abs() < 1e-12 && a.1.abs() < 1e-12);
        // At the hand-over both descriptions are the same pose.
        let h = (0.004f64 / 0.03).atan().to_degrees();
        for (p, q) in at(h - 1e-9).iter().zip(at(h + 1e-9)) {
            assert!((p.0 - q.0).abs() < 1e-9 && (p.1 - q.1).abs() < 1e-9);
        }
    }

    #[test]
    fn the_grid_has_a_titled_cell_per_combination_and_says_why_one_is_empty() {
        use super::{truth_pose, write_grid, Cell};
        use plotters::style::RGBColor;
        let sc = Scenario::r1().unwrap();
        let s = crate::sim::Truth {
            t: 1.0,
            theta_o: 0.1,
            theta_t: sc.start.theta_t,
            theta_g: sc.start.theta_g,
            p_g: [0.1, 0.1],
            p_s: [0.1, 0.1],
            contact_b: true,
            ..crate::sim::Truth::default()
        };
        let cells = [
            Cell {
                title: "box/stick/wood".into(),
                scene: Ok((
                    &sc,
                    vec![(
                        RGBColor(0, 0, 255),
                        truth_pose(&sc, &s, "closed ok 5.7°".into()),
                    )],
                )),
            },
            Cell {
                title: "flat_box/stick/wood".into(),
                scene: Err("no plan: no tool angle holds it".into()),
            },
        ];
        let dir = std::env::temp_dir().join(format!("tactool-grid-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        write_grid(&dir, "grid", "a grid", 2, &cells).unwrap();
        let svg = std::fs::read_to_string(dir.join("grid.svg")).unwrap();
        for text in [
            "box/stick/wood",
            "closed ok 5.7°",
            "flat_box/stick/wood",
            "no plan: no tool angle holds it",
        ] {
            assert!(svg.contains(text), "{text} missing");
        }
        assert!(std::fs::metadata(dir.join("grid.png")).unwrap().len() > 0);
        std::fs::remove_dir_all(&dir).ok();
    }
}
