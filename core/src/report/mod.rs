//! Files written for people: the trajectory as CSV, and plots (PNG and SVG).
mod chart;
pub mod scene;

use crate::model::blocks::{KnotStatics, N_EQ};
use crate::model::transcription::kinematics;
use crate::model::{Scenario, Trajectory};
use crate::nlp::Block;
use std::io::Write;
use std::path::Path;

pub use chart::{chart, line_chart, Band, Mark, Plot, Series};

/// The eight cone margins (A±, B±, C±, V±) at knot k, from the model's own
/// block: what the plan keeps >= 0.
pub fn cone_margins(sc: &Scenario, t: &Trajectory, k: usize) -> [f64; 8] {
    let z = t.knot(k);
    let mut out = [0.0; 14];
    KnotStatics::new(sc).eval(&z, &mut out);
    std::array::from_fn(|i| out[N_EQ + i])
}

/// Writes `trajectory.csv`, `angles`, `forces`, `cone_margins` and `scene`
/// (each `.png` and `.svg`) into `dir`.
pub fn write_plan(dir: &Path, sc: &Scenario, t: &Trajectory) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)
        .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", dir.display()))?;
    write_csv(&dir.join("trajectory.csv"), sc, t)?;
    let time: Vec<f64> = (0..t.knots()).map(|k| k as f64 * sc.dt).collect();
    let series = |name: &'static str, f: &dyn Fn(usize) -> f64| Series {
        name,
        points: (0..t.knots()).map(|k| (time[k], f(k))).collect(),
    };
    chart::line_chart(
        dir,
        "angles",
        "Angles",
        "degrees",
        &[
            series("θ_O object", &|k| t.theta_o[k].to_degrees()),
            series("θ_T tool", &|k| t.theta_t[k].to_degrees()),
            series("θ_G gripper", &|k| t.theta_g[k].to_degrees()),
        ],
    )?;
    chart::line_chart(
        dir,
        "forces",
        "Forces",
        "newtons",
        &[
            series("w_G x", &|k| t.w_g[k][0]),
            series("w_G y", &|k| t.w_g[k][1]),
            series("w_E x", &|k| t.w_e[k][0]),
            series("w_E y", &|k| t.w_e[k][1]),
            series("w_TO x", &|k| t.w_to[k][0]),
            series("w_TO y", &|k| t.w_to[k][1]),
        ],
    )?;
    let margins: Vec<[f64; 8]> = (0..t.knots()).map(|k| cone_margins(sc, t, k)).collect();
    const NAMES: [&str; 8] = ["A-", "A+", "B-", "B+", "C-", "C+", "V-", "V+"];
    let cone_series: Vec<Series> = (0..8)
        .map(|i| Series {
            name: NAMES[i],
            points: (0..t.knots()).map(|k| (time[k], margins[k][i])).collect(),
        })
        .collect();
    chart::line_chart(
        dir,
        "cone_margins",
        "Friction and vertex cone margins (>= 0)",
        "newtons",
        &cone_series,
    )?;
    scene::write(dir, sc, &scene::plan_poses(sc, t))?;
    Ok(())
}

fn write_csv(path: &Path, sc: &Scenario, t: &Trajectory) -> anyhow::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(
        f,
        "k,t_s,theta_o,theta_t,theta_g,w_g_x,w_g_y,w_e_x,w_e_y,w_to_x,w_to_y,p_s_x,p_s_y"
    )?;
    for k in 0..t.knots() {
        let p = kinematics(sc, t.state(k));
        let z = t.knot(k).map(|v| v.to_string()).join(",");
        writeln!(f, "{k},{},{z},{},{}", k as f64 * sc.dt, p.p_s[0], p.p_s[1])?;
    }
    f.flush()?;
    Ok(())
}
