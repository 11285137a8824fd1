//! `tactool bench-grpc`: SolveMpcStep over gRPC against the in-process
//! solve (M2), and throughput with ghz at 1, 2 and 4 concurrent clients.
//! The server is this binary's `serve`, started for the run.
use crate::model::mpc::{run_cases, M1_KNOT, M1_SLIP_DEG};
use crate::model::plan::plan;
use crate::model::{Scenario, SolveOptions, State};
use crate::service::client;
use crate::stats::{median, percentile as pct};
use crate::tools::{start_listening, which};
use crate::wire::pb;
use prost::Message;
use std::process::Command;
use std::time::Instant;

/// What `tactool bench-grpc` runs (its flags: `cli::BenchGrpcArgs`).
#[derive(Debug, Clone)]
pub struct GrpcBench {
    /// Worker processes of the server started for the benchmark.
    pub workers: usize,
    /// M2 steps per run.
    pub steps: usize,
    /// Runs of M2 (over gRPC and in process, alternating).
    pub runs: usize,
    /// Requests per ghz concurrency level (per client).
    pub ghz_requests: usize,
}

pub fn run(a: &GrpcBench) -> anyhow::Result<i32> {
    if cfg!(debug_assertions) {
        eprintln!("tactool bench-grpc: debug build; use --release for meaningful times");
    }
    let workers = a.workers.to_string();
    let (_server, addr) = start_listening(&[
        "serve",
        "--listen",
        "127.0.0.1:0",
        "--workers",
        &workers,
        "--queue",
        "64",
    ])?;
    bench(a, &addr)
}

fn bench(a: &GrpcBench, addr: &str) -> anyhow::Result<i32> {
    anyhow::ensure!(!addr.is_empty(), "the benchmark server did not start");
    let sc = Scenario::r1()?;
    let opts = SolveOptions::default();
    let p = plan(&sc, &opts)?.report;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let mut c = rt.block_on(client::connect(&format!("http://{addr}")))?;
    let (mut rtt, mut remote, mut local) = (Vec::new(), Vec::new(), Vec::new());
    let (mut local_it, mut remote_it) = (Vec::new(), Vec::new());
    // ghz's request: the first warm-started step whose encoding ghz can take.
    let mut ghz_request = None;
    for _ in 0..a.runs {
        let cases = run_cases(
            &sc,
            &p.trajectory,
            &p.x,
            M1_KNOT,
            M1_SLIP_DEG.to_radians(),
            a.steps,
            &opts,
        )?;
        local.extend(cases.m2.iter().map(|r| r.solve_ms));
        local_it.extend(cases.m2.iter().map(|r| f64::from(r.iterations)));
        rt.block_on(async {
            let gplan = c
                .plan_trajectory(client::plan_request(client::r1()))
                .await?
                .into_inner();
            let theta: Vec<f64> = gplan.knots.iter().map(|k| k.theta_o).collect();
            let k = &gplan.knots[M1_KNOT];
            let mut x_hat = State::new(k.theta_o, k.theta_t + M1_SLIP_DEG.to_radians(), k.theta_g);
            let mut warm = gplan.solution.map(|s| pb::Solution {
                z_l: vec![],
                z_u: vec![],
                lambda: vec![],
                ..s
            });
            let mut shift = M1_KNOT as u32;
            for j in 0..=a.steps {
                let req = client::mpc_request(
                    client::r1(),
                    x_hat,
                    theta.clone(),
                    (M1_KNOT + j) as u32,
                    warm.take(),
                    shift,
                );
                if j > 0 && ghz_request.is_none() {
                    ghz_request = ghz_safe(req.encode_to_vec()).map(|b| (j, b));
                }
                let t0 = Instant::now();
                let r = c.solve_mpc_step(req).await?.into_inner();
                let ms = t0.elapsed().as_secs_f64() * 1e3;
                let s = r.summary.unwrap_or_default();
                if j > 0 {
                    rtt.push(ms);
                    remote.push(s.solve_ms);
                    remote_it.push(f64::from(s.iterations));
                }
                let x1 = r.command.and_then(|c| c.x_1).unwrap_or_default();
                x_hat = State::new(x1.theta_o, x1.theta_t, x1.theta_g);
                warm = r.solution;
                shift = 1;
            }
            anyhow::Ok(())
        })?;
    }
    let overhead: Vec<f64> = rtt.iter().zip(&remote).map(|(a, b)| a - b).collect();
    println!("SolveMpcStep, M2 ({} steps x {} runs):", a.steps, a.runs);
    println!("  {:<28} {:>9} {:>9}", "", "p50 ms", "p99 ms");
    println!(
        "  {:<28} {:>9.2} {:>9.2}",
        "in-process solve",
        median(&local),
        pct(&local, 0.99)
    );
    println!(
        "  {:<28} {:>9.2} {:>9.2}",
        "gRPC round trip",
        median(&rtt),
        pct(&rtt, 0.99)
    );
    println!(
        "  {:<28} {:>9.2} {:>9.2}",
        "solve inside the worker",
        median(&remote),
        pct(&remote, 0.99)
    );
    println!(
        "  {:<28} {:>9.2} {:>9.2}",
        "overhead (trip - solve)",
        median(&overhead),
        pct(&overhead, 0.99)
    );
    println!(
        "  round trip / in-process median: {:.3}",
        median(&rtt) / median(&local)
    );
    println!(
        "  iterations (median): in process {}, in the worker {}",
        median(&local_it),
        median(&remote_it)
    );

    let Some(ghz) = which("ghz") else {
        println!("ghz not found (scripts/setup.sh installs it): throughput skipped");
        return Ok(0);
    };
    let Some((step, req)) = ghz_request else {
        println!("no M2 step's encoding is free of `{{{{` (ghz reads it as a template): throughput skipped");
        return Ok(0);
    };
    let data = std::env::temp_dir().join(format!("tactool-ghz-{}.bin", std::process::id()));
    std::fs::write(&data, req)?;
    println!(
        "\nThroughput (ghz, M2's warm-started step {step}, {} workers):",
        a.workers
    );
    println!(
        "  {:>7} {:>9} {:>9} {:>9} {:>9}",
        "clients", "req/s", "mean ms", "p50 ms", "p99 ms"
    );
    let mut ghz_failed = false;
    for conc in [1usize, 2, 4] {
        let out = Command::new(&ghz)
            // Descriptors from server reflection (ghz's own proto parser
            // predates proto3 `optional`).
            .arg("--insecure")
            .args(["--call", "tactool.v1.Planner/SolveMpcStep", "--binary-file"])
            .arg(&data)
            .args([
                "-c",
                &conc.to_string(),
                "-n",
                &(a.ghz_requests * conc).to_string(),
                "--format",
                "json",
                addr,
            ])
            .output()?;
        let Ok(v) = serde_json::from_slice::<serde_json::Value>(&out.stdout) else {
            let why = String::from_utf8_lossy(&out.stderr);
            println!("  {conc:>7} ghz failed ({}): {}", out.status, why.trim());
            ghz_failed = true;
            continue;
        };
        let lat = |p: u64| {
            v["latencyDistribution"]
                .as_array()
                .and_then(|a| a.iter().find(|d| d["percentage"].as_u64() == Some(p)))
                .and_then(|d| d["latency"].as_f64())
                .map_or(f64::NAN, |ns| ns / 1e6)
        };
        println!(
            "  {:>7} {:>9.1} {:>9.2} {:>9.2} {:>9.2}",
            conc,
            v["rps"].as_f64().unwrap_or(f64::NAN),
            v["average"].as_f64().map_or(f64::NAN, |ns| ns / 1e6),
            lat(50),
            lat(99)
        );
        let errors = v["statusCodeDistribution"]
            .as_object()
            .map(|m| m.keys().filter(|k| *k != "OK").count())
            .unwrap_or(0);
        if errors > 0 {
            println!("          status codes: {}", v["statusCodeDistribution"]);
            ghz_failed = true;
        }
    }
    let _ = std::fs::remove_file(&data);
    Ok(i32::from(ghz_failed))
}

/// `bytes` if ghz can send them. ghz parses even `--binary-file` data as a Go
/// template (bojand/ghz#284), so an encoding with the bytes `{{` anywhere (a
/// double of the warm start can hold them) fails before the first call.
fn ghz_safe(bytes: Vec<u8>) -> Option<Vec<u8>> {
    (!bytes.windows(2).any(|w| w == b"{{")).then_some(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ghz_gets_only_encodings_without_a_template_opening() {
        // 0x7b is `{`: a double whose low bytes are 7b 7b, as in the one
        // that broke the benchmark, and its neighbour one unit below.
        let solution = |bits: u64| pb::Solution {
            x: vec![f64::from_bits(bits)],
            ..Default::default()
        };
        let bad = solution(0x3fd0_0000_0000_7b7b).encode_to_vec();
        let good = solution(0x3fd0_0000_0000_7b7a).encode_to_vec();
        assert!(ghz_safe(bad).is_none());
        assert_eq!(ghz_safe(good.clone()), Some(good));
    }
}
