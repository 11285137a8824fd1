//! Line charts, drawn once for both backends (PNG and SVG).
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

/// One named curve.
pub struct Series {
    pub name: &'static str,
    pub points: Vec<(f64, f64)>,
}

/// A shaded band between two curves: (x, low, high).
pub struct Band {
    pub name: &'static str,
    pub points: Vec<(f64, f64, f64)>,
}

/// A vertical line at `x` (an event: a disturbance, a contact loss).
#[derive(Debug, Clone)]
pub struct Mark {
    pub name: String,
    pub x: f64,
}

/// What one chart shows.
#[derive(Default)]
pub struct Plot<'a> {
    pub series: &'a [Series],
    pub bands: &'a [Band],
    pub marks: &'a [Mark],
    /// The y-axis spans only the data before this x (`None`: all of it);
    /// what lies beyond is drawn at its edge (plotters clamps to the
    /// plotting area).
    pub y_from_before: Option<f64>,
}

const FONT: &[u8] = include_bytes!("../../../assets/DejaVuSans.ttf");

/// Registers the embedded font, so that no system font is needed.
pub fn register_font() -> anyhow::Result<()> {
    static ONCE: Once = Once::new();
    let mut result = Ok(());
    ONCE.call_once(|| {
        result = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
            .map_err(|_| anyhow::anyhow!("the embedded font could not be loaded"));
    });
    result
}

pub(super) fn draw_err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow::anyhow!("plotting failed: {e:?}")
}

/// Writes `dir/stem.png` and `dir/stem.svg`.
pub fn line_chart(
    dir: &Path,
    stem: &str,
    title: &str,
    y_label: &str,
    series: &[Series],
) -> anyhow::Result<()> {
    chart(
        dir,
        stem,
        title,
        y_label,
        &Plot {
            series,
            ..Plot::default()
        },
    )
}

/// [`line_chart`] with bands and marks: `dir/stem.png` and `dir/stem.svg`.
pub fn chart(
    dir: &Path,
    stem: &str,
    title: &str,
    y_label: &str,
    plot: &Plot,
) -> anyhow::Result<()> {
    register_font()?;
    let png = dir.join(format!("{stem}.png"));
    let svg = dir.join(format!("{stem}.svg"));
    draw(
        BitMapBackend::new(&png, (900, 520)).into_drawing_area(),
        title,
        y_label,
        plot,
    )?;
    draw(
        SVGBackend::new(&svg, (900, 520)).into_drawing_area(),
        title,
        y_label,
        plot,
    )?;
    Ok(())
}

fn bounds(plot: &Plot) -> ((f64, f64), (f64, f64)) {
    let bands = plot
        .bands
        .iter()
        .flat_map(|b| b.points.iter().flat_map(|&(x, lo, hi)| [(x, lo), (x, hi)]));
    let pts = plot
        .series
        .iter()
        .flat_map(|s| s.points.iter().copied())
        .chain(bands);
    let (mut x0, mut x1) = (f64::MAX, f64::MIN);
    let (mut y, mut y_before) = ((f64::MAX, f64::MIN), (f64::MAX, f64::MIN));
    let cut = plot.y_from_before.unwrap_or(f64::INFINITY);
    for (x, v) in pts.filter(|(x, y)| x.is_finite() && y.is_finite()) {
        (x0, x1) = (x0.min(x), x1.max(x));
        y = (y.0.min(v), y.1.max(v));
        if x < cut {
            y_before = (y_before.0.min(v), y_before.1.max(v));
        }
    }
    if x0 > x1 {
        return ((0.0, 1.0), (0.0, 1.0));
    }
    // No data before the cut: the whole extent.
    let (y0, y1) = if y_before.0 <= y_before.1 {
        y_before
    } else {
        y
    };
    let pad = ((y1 - y0) * 0.05).max(1e-6);
    ((x0, x1.max(x0 + 1e-9)), (y0 - pad, y1 + pad))
}

/// The runs of consecutive points that `ok` accepts: a step without a
/// finite value (no trial had one) leaves a gap, where plotters would draw
/// it at the plot's edge.
fn finite_runs<T>(points: &[T], ok: impl Fn(&T) -> bool) -> impl Iterator<Item = &[T]> {
    points.split(move |p| !ok(p)).filter(|run| !run.is_empty())
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    y_label: &str,
    plot: &Plot,
) -> anyhow::Result<()> {
    root.fill(&WHITE).map_err(draw_err)?;
    let ((x0, x1), (y0, y1)) = bounds(plot);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc(y_label)
        .draw()
        .map_err(draw_err)?;
    for (i, b) in plot.bands.iter().enumerate() {
        let color = Palette99::pick(i).mix(0.25);
        let runs = finite_runs(&b.points, |&(x, lo, hi)| {
            x.is_finite() && lo.is_finite() && hi.is_finite()
        });
        let polygons = runs.map(|run| {
            let upper = run.iter().map(|&(x, _, hi)| (x, hi));
            let lower = run.iter().rev().map(|&(x, lo, _)| (x, lo));
            Polygon::new(upper.chain(lower).collect::<Vec<_>>(), color.filled())
        });
        chart
            .draw_series(polygons)
            .map_err(draw_err)?
            .label(b.name)
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 18, y + 5)], color.filled()));
    }
    for (i, m) in plot.marks.iter().enumerate() {
        let color = Palette99::pick(i + 5).to_rgba();
        chart
            .draw_series(LineSeries::new(
                [(m.x, y0), (m.x, y1)],
                color.stroke_width(1),
            ))
            .map_err(draw_err)?
            .label(m.name.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(1))
            });
    }
    for (i, s) in plot.series.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let runs = finite_runs(&s.points, |&(x, y)| x.is_finite() && y.is_finite());
        let lines = runs.map(|run| PathElement::new(run.to_vec(), color.stroke_width(2)));
        chart
            .draw_series(lines)
            .map_err(draw_err)?
            .label(s.name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(draw_err)?;
    root.present().map_err(draw_err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The y-axis `bounds` gives a plot of `points` cut at `before`.
    fn y_axis(points: Vec<(f64, f64)>, before: Option<f64>) -> (f64, f64) {
        let series = [Series { name: "s", points }];
        let plot = Plot {
            series: &series,
            y_from_before: before,
            ..Plot::default()
        };
        bounds(&plot).1
    }

    #[test]
    fn the_y_axis_spans_the_data_before_the_cut_padded_by_five_percent() {
        let pts = vec![(0.0, -1.0), (1.0, 2.0), (2.0, 100.0)];
        let near = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() + (a.1 - b.1).abs() < 1e-9;
        // All of it: −1 to 100, padded by 101 × 0.05.
        let all = y_axis(pts.clone(), None);
        assert!(near(all, (-6.05, 105.05)), "{all:?}");
        // Before x = 1.5: −1 to 2, padded by 3 × 0.05.
        let cut = y_axis(pts.clone(), Some(1.5));
        assert!(near(cut, (-1.15, 2.15)), "{cut:?}");
        // Nothing before the cut: all of it.
        assert_eq!(y_axis(pts.clone(), Some(-1.0)), all);
        assert_eq!(y_axis(vec![], Some(1.0)), (0.0, 1.0));
    }

    /// The SVG of `plot`, drawn into a temporary directory.
    fn svg_of(stem: &str, plot: &Plot) -> String {
        let dir = std::env::temp_dir().join(format!("tactool-chart-{stem}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        chart(&dir, stem, "t", "y", plot).unwrap();
        let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        svg
    }

    /// The vertices of each `<polyline>` in `svg` drawn 2 px wide (the
    /// series' lines and their legend samples; the mesh is 1 px).
    fn polylines(svg: &str) -> Vec<Vec<(f64, f64)>> {
        svg.split("<polyline")
            .skip(1)
            .filter(|p| p.contains("stroke-width=\"2\""))
            .filter_map(|p| {
                let pts = p.split("points=\"").nth(1)?.split('"').next()?;
                Some(
                    pts.split_whitespace()
                        .filter_map(|xy| {
                            let (x, y) = xy.split_once(',')?;
                            Some((x.parse().ok()?, y.parse().ok()?))
                        })
                        .collect(),
                )
            })
            .collect()
    }

    #[test]
    fn a_step_without_a_finite_value_leaves_a_gap_in_its_line() {
        // x 0–4, y 0–2 but for x = 2, where no trial had a value.
        let series = [Series {
            name: "s",
            points: vec![
                (0.0, 0.0),
                (1.0, 1.0),
                (2.0, f64::NAN),
                (3.0, 2.0),
                (4.0, 1.0),
            ],
        }];
        let bands = [Band {
            name: "b",
            points: vec![
                (0.0, -0.1, 0.1),
                (1.0, 0.9, 1.1),
                (2.0, f64::NAN, f64::NAN),
                (3.0, 1.9, 2.1),
            ],
        }];
        let plot = Plot {
            series: &series,
            bands: &bands,
            ..Plot::default()
        };
        let svg = svg_of("gap", &plot);
        // The series' line is drawn in two pieces of two vertices each (the
        // legend's sample is a third polyline of two), none at x = 2.
        let lines = polylines(&svg);
        assert_eq!(lines.len(), 3, "{lines:?}");
        assert!(lines.iter().all(|l| l.len() == 2), "{lines:?}");
        // The two pieces: x 0–1 and x 3–4, so one's end lies left of the
        // other's start with a gap of two x-units between them (a unit is
        // the first piece's width; the legend's sample is 18 px wide).
        let mut pieces: Vec<&Vec<(f64, f64)>> =
            lines.iter().filter(|l| l[1].0 - l[0].0 > 30.0).collect();
        pieces.sort_by(|a, b| a[0].0.total_cmp(&b[0].0));
        assert_eq!(pieces.len(), 2, "{lines:?}");
        let unit = pieces[0][1].0 - pieces[0][0].0;
        let gap = pieces[1][0].0 - pieces[0][1].0;
        assert!((gap / unit - 2.0).abs() < 0.05, "gap {gap}, unit {unit}");
        // The band: one polygon per finite run, 4 vertices (x 0–1) and 2 (x 3).
        let polygons = svg.matches("<polygon").count();
        assert_eq!(polygons, 2, "{svg}");
    }

    #[test]
    fn data_beyond_the_y_axis_is_drawn_at_its_edge() {
        let series = [Series {
            name: "s",
            points: vec![(0.0, -1.0), (1.0, 0.5), (2.0, -1e3), (3.0, 1e3)],
        }];
        let bands = [Band {
            name: "b",
            points: vec![(0.0, -1.0, 1.0), (3.0, -1e3, 1e3)],
        }];
        let plot = Plot {
            series: &series,
            bands: &bands,
            y_from_before: Some(1.5),
            ..Plot::default()
        };
        let svg = svg_of("clipped", &plot);
        // Every drawn vertex inside the canvas (900 × 520), and the axes'
        // labels those of x in 0–3 and y near ±1, not ±1000.
        let coords: Vec<f64> = svg
            .split(['"', ' ', ','])
            .filter_map(|t| t.parse::<f64>().ok())
            .collect();
        assert!(
            coords.iter().all(|&c| (-1.0..=901.0).contains(&c)),
            "{coords:?}"
        );
        let labels: Vec<f64> = svg
            .split("</text>")
            .filter_map(|t| t.rsplit('>').next()?.trim().parse::<f64>().ok())
            .collect();
        assert!(labels.len() > 4, "{labels:?}");
        assert!(labels.iter().all(|v| v.abs() <= 3.0), "{labels:?}");
    }
}
