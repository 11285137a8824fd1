//! Ipopt loads this crate's cdylib the way it loads HSL: here Ipopt 3.11
//! finds it as `libhsl.so` on the library path (nothing registered MA27
//! routines in that process), as 3.14 does with `hsllib`. The solve runs in
//! a child process, because the loader reads LD_LIBRARY_PATH at start-up.
use ipopt_ffi::{LinearSolver, Problem, Solver, StartingPoint};
use std::path::PathBuf;
use std::process::Command;

/// HS071 (Hock & Schittkowski): f* = 17.0140173.
struct Hs071;

impl Problem for Hs071 {
    fn num_variables(&self) -> usize {
        4
    }
    fn num_constraints(&self) -> usize {
        2
    }
    fn variable_bounds(&self, lo: &mut [f64], hi: &mut [f64]) {
        lo.fill(1.0);
        hi.fill(5.0);
    }
    fn constraint_bounds(&self, lo: &mut [f64], hi: &mut [f64]) {
        lo.copy_from_slice(&[25.0, 40.0]);
        hi.copy_from_slice(&[2e19, 40.0]);
    }
    fn jacobian_structure(&self) -> Vec<(usize, usize)> {
        (0..2).flat_map(|r| (0..4).map(move |c| (r, c))).collect()
    }
    fn hessian_structure(&self) -> Vec<(usize, usize)> {
        (0..4).flat_map(|r| (0..=r).map(move |c| (r, c))).collect()
    }
    fn objective(&self, x: &[f64]) -> Option<f64> {
        Some(x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2])
    }
    fn gradient(&self, x: &[f64], g: &mut [f64]) -> bool {
        g[0] = x[0] * x[3] + x[3] * (x[0] + x[1] + x[2]);
        g[1] = x[0] * x[3];
        g[2] = x[0] * x[3] + 1.0;
        g[3] = x[0] * (x[0] + x[1] + x[2]);
        true
    }
    fn constraints(&self, x: &[f64], g: &mut [f64]) -> bool {
        g[0] = x[0] * x[1] * x[2] * x[3];
        g[1] = x.iter().map(|v| v * v).sum();
        true
    }
    fn jacobian_values(&self, x: &[f64], v: &mut [f64]) -> bool {
        v[..4].copy_from_slice(&[
            x[1] * x[2] * x[3],
            x[0] * x[2] * x[3],
            x[0] * x[1] * x[3],
            x[0] * x[1] * x[2],
        ]);
        for i in 0..4 {
            v[4 + i] = 2.0 * x[i];
        }
        true
    }
    fn hessian_values(&self, x: &[f64], s: f64, l: &[f64], v: &mut [f64]) -> bool {
        // Lower triangle, row by row: (0,0) (1,0) (1,1) (2,0) (2,1) (2,2) (3,0..3).
        v[0] = s * 2.0 * x[3] + l[1] * 2.0;
        v[1] = s * x[3] + l[0] * x[2] * x[3];
        v[2] = l[1] * 2.0;
        v[3] = s * x[3] + l[0] * x[1] * x[3];
        v[4] = l[0] * x[0] * x[3];
        v[5] = l[1] * 2.0;
        v[6] = s * (2.0 * x[0] + x[1] + x[2]) + l[0] * x[1] * x[2];
        v[7] = s * x[0] + l[0] * x[0] * x[2];
        v[8] = s * x[0] + l[0] * x[0] * x[1];
        v[9] = l[1] * 2.0;
        true
    }
}

/// The cdylib cargo built beside this test (target/<profile>/).
fn cdylib() -> PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    let deps = exe.parent().expect("deps dir");
    [
        deps.join("libtactool_hsl.so"),
        deps.join("../libtactool_hsl.so"),
    ]
    .into_iter()
    .find(|p| p.exists())
    .expect("libtactool_hsl.so next to the test binary")
}

#[test]
fn ipopt_loads_the_library_as_libhsl() {
    let dir = std::env::temp_dir().join(format!("tactool-hsl-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let link = dir.join("libhsl.so");
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink(cdylib(), &link).unwrap();
    let out = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "child_solve", "--ignored", "--nocapture"])
        .env("LD_LIBRARY_PATH", &dir)
        .env("TACTOOL_HSL_DIR", &dir)
        .output()
        .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && text.contains("1 passed"),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Run by [`ipopt_loads_the_library_as_libhsl`] in a child process.
#[test]
#[ignore = "runs in the child process of ipopt_loads_the_library_as_libhsl"]
fn child_solve() {
    let dir = std::env::var("TACTOOL_HSL_DIR").expect("run by the parent test");
    // MUMPS selected for the wrapper (so it registers nothing), MA27 asked
    // of Ipopt: Ipopt must load libhsl.so, i.e. our library.
    let sol = Solver::new()
        .linear_solver(LinearSolver::Mumps)
        .str_option("linear_solver", "ma27")
        .str_option("linear_system_scaling", "none")
        .solve(&Hs071, &StartingPoint::primal(vec![1.0, 5.0, 5.0, 1.0]))
        .unwrap();
    assert!(sol.status.is_success(), "{:?}", sol.status);
    assert!(
        (sol.objective - 17.014_017_3).abs() < 1e-6,
        "{}",
        sol.objective
    );
    let maps = std::fs::read_to_string("/proc/self/maps").unwrap();
    let ours = std::fs::canonicalize(cdylib()).unwrap();
    assert!(
        maps.contains(ours.to_string_lossy().as_ref()),
        "our library is not mapped (dir {dir})"
    );
}
