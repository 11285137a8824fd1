//! Ipopt loads this crate's cdylib the way it loads HSL: it finds it as
//! `libhsl.so` on the library path (nothing registered MA27 routines in
//! that process), Ipopt 3.11 through its LSL loader and 3.14 through
//! `hsllib`'s default. The solve runs in a child process, because the
//! loader reads LD_LIBRARY_PATH at start-up.
#[path = "../../ipopt-ffi/tests/common/mod.rs"]
mod common;
use common::{assert_hs071_optimum, start, Hs071};
use ipopt_ffi::{LinearSolver, Solver};
use std::path::PathBuf;
use std::process::Command;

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
    // MUMPS selected for the wrapper (so it registers nothing and does not
    // open the library itself), MA27 asked of Ipopt: Ipopt must load
    // libhsl.so, i.e. our library.
    // Looked for during the solve: Ipopt 3.14 unloads the library when the
    // solve's objects go, so after it the map no longer shows it.
    let ours = std::fs::canonicalize(cdylib()).unwrap();
    let ours = ours.to_string_lossy();
    let mut mapped = false;
    let sol = Solver::new()
        .linear_solver(LinearSolver::Mumps)
        .str_option("linear_solver", "ma27")
        .str_option("linear_system_scaling", "none")
        .on_iteration(|_| {
            let maps = std::fs::read_to_string("/proc/self/maps").unwrap_or_default();
            mapped |= maps.contains(ours.as_ref());
            true
        })
        .solve(&Hs071::default(), &start())
        .unwrap();
    assert_hs071_optimum(&sol);
    assert!(
        mapped,
        "our library is not mapped during the solve (dir {dir})"
    );
}
