//! Bad input ends before any solve, with a message naming the field and value.
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};
use tactool::model::Scenario;

const R1: &str = include_str!("../scenarios/box_stick.toml");

fn plan_with(toml: &str, extra: &[&str]) -> (i32, String, String) {
    static COUNT: AtomicUsize = AtomicUsize::new(0);
    let path = std::env::temp_dir().join(format!(
        "tactool-validation-{}-{}.toml",
        std::process::id(),
        COUNT.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::write(&path, toml).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_tactool"))
        .args(["plan", "--json", "--scenario"])
        .arg(&path)
        .args(extra)
        .output()
        .unwrap();
    std::fs::remove_file(&path).ok();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Invalid input's own exit status (README: 1 failed, 2 infeasible).
const EXIT_INVALID: i32 = 3;

fn rejects(toml: &str, extra: &[&str], words: &[&str]) {
    let (code, stdout, stderr) = plan_with(toml, extra);
    assert_eq!(code, EXIT_INVALID, "{stderr}");
    assert!(stdout.is_empty(), "no solve, no JSON: {stdout}");
    for w in words {
        assert!(stderr.contains(w), "message {stderr:?} lacks {w:?}");
    }
}

#[test]
fn the_unchanged_file_is_accepted() {
    assert!(Scenario::from_toml(R1, "test").is_ok());
}

#[test]
fn missing_field_is_named() {
    rejects(
        &R1.replace("mass = 0.05\n", ""),
        &[],
        &["missing field", "mass"],
    );
}

#[test]
fn negative_mass_is_named() {
    rejects(
        &R1.replace("mass = 0.10", "mass = -0.10"),
        &[],
        &["object.mass", "-0.1"],
    );
    rejects(
        &R1.replace("mass = 0.05", "mass = -1.0"),
        &[],
        &["tool.mass", "-1"],
    );
}

#[test]
fn non_positive_friction_is_named() {
    rejects(
        &R1.replace("mu_b = 0.5", "mu_b = 0.0"),
        &[],
        &["friction.mu_b", "= 0"],
    );
    rejects(
        &R1.replace("mu_c = 0.8", "mu_c = -0.8"),
        &[],
        &["friction.mu_c", "-0.8"],
    );
}

#[test]
fn nan_is_named() {
    rejects(
        &R1.replace("mu_a = 0.6", "mu_a = nan"),
        &[],
        &["friction.mu_a", "NaN"],
    );
    rejects(
        &R1.replace("com = [0.0, 0.08]", "com = [0.0, inf]"),
        &[],
        &["tool.com", "inf"],
    );
}

#[test]
fn goal_outside_bounds_is_named() {
    rejects(
        R1,
        &["--goal-deg", "45"],
        &["task.goal", "(45°)", "bounds.theta_o"],
    );
    rejects(
        &R1.replace("goal_deg = 20.0", "goal_deg = -5.0"),
        &[],
        &["task.goal", "(-5°)"],
    );
}

#[test]
fn horizon_limits_are_named() {
    rejects(R1, &["--horizon", "0"], &["task.horizon", "= 0"]);
    rejects(
        R1,
        &["--horizon", "5000"],
        &["task.horizon", "5000", "2000"],
    );
}

#[test]
fn unknown_library_part_lists_the_known_ones() {
    rejects(
        &R1.replace(
            "[tool]\ntip = [0.0, 0.18]\ncom = [0.0, 0.08]\nmass = 0.05\n",
            "",
        )
        .replace("g = 9.81", "g = 9.81\ntool = \"wand\""),
        &[],
        &["wand", "stick"],
    );
}

#[test]
fn absurd_finite_values_are_out_of_range_not_solved() {
    // Finite, but no tabletop task: refused before Ipopt, printed short.
    rejects(
        &R1.replace("mass = 0.10", "mass = 1e308"),
        &[],
        &["object.mass = 1e308", "[0.001, 100] kg"],
    );
    rejects(
        &R1.replace("tip = [0.0, 0.18]", "tip = [0.0, 1e300]"),
        &[],
        &["tool.tip[1] = 1e300", "[-1, 1] m"],
    );
    rejects(
        &R1.replace("goal_deg = 20.0", "goal_deg = 1e308"),
        &[],
        &["task.goal"],
    );
    rejects(
        &R1.replace("mu_a = 0.6", "mu_a = 5e-324"),
        &[],
        &["friction.mu_a = 5e-324"],
    );
}

#[test]
fn extra_array_elements_are_refused() {
    let start = R1
        .lines()
        .find(|l| l.starts_with("start_deg"))
        .expect("R1 has start_deg");
    let junk = start.replace(']', ", \"junk\"]");
    rejects(&R1.replace(start, &junk), &[], &["start_deg"]);
    let four = start.replace(']', ", 1.0]");
    rejects(&R1.replace(start, &four), &[], &["an array of 3 numbers"]);
}

/// R1's polygon line replaced by `poly`.
fn with_polygon(poly: &str) -> String {
    let line = R1
        .lines()
        .find(|l| l.starts_with("polygon"))
        .expect("R1 has a polygon");
    R1.replace(line, &format!("polygon = {poly}"))
}

#[test]
fn self_intersecting_and_repeated_vertices_are_refused() {
    // A bow tie with positive signed area: the sign check alone passes it.
    rejects(
        &with_polygon("[[0.0, 0.0], [0.1, 0.0], [0.0, 0.1], [0.02, 0.12]]"),
        &[],
        &["object.polygon", "edges", "simple"],
    );
    rejects(
        &with_polygon("[[0.0, 0.0], [0.1, 0.0], [0.1, 0.0], [0.1, 0.1], [0.0, 0.1]]"),
        &[],
        &["object.polygon[2]", "repeats vertex 1"],
    );
}

#[test]
fn a_huge_name_is_refused_and_not_echoed_whole() {
    let name = "n".repeat(100_000);
    let line = R1
        .lines()
        .find(|l| l.starts_with("name"))
        .expect("R1 has a name");
    let (code, _, stderr) = plan_with(&R1.replace(line, &format!("name = \"{name}\"")), &[]);
    assert_eq!(code, EXIT_INVALID, "{stderr}");
    assert!(stderr.contains("100000 characters"), "{stderr}");
    assert!(stderr.len() < 1000, "{} bytes of message", stderr.len());
}

#[test]
fn a_bad_argument_is_invalid_input() {
    let (code, _, stderr) = plan_with(R1, &["--horizon", "-1"]);
    assert_eq!(code, EXIT_INVALID, "{stderr}");
    assert!(stderr.contains("-1"), "{stderr}");
}

#[test]
fn an_out_path_that_is_a_file_is_refused_before_solving() {
    let file = std::env::temp_dir().join(format!("tactool-out-{}", std::process::id()));
    std::fs::write(&file, "").unwrap();
    let (code, stdout, stderr) = plan_with(R1, &["--out", &file.to_string_lossy()]);
    std::fs::remove_file(&file).ok();
    assert_eq!(code, EXIT_INVALID, "{stderr}");
    assert!(stdout.is_empty(), "solved before refusing: {stdout}");
    assert!(stderr.contains(&*file.to_string_lossy()), "{stderr}");
}

#[test]
fn an_option_ipopt_refuses_is_invalid_input_with_ipopt_s_reason() {
    let (code, _, stderr) = plan_with(
        R1,
        &["--linear-solver", "mumps", "--ipopt", "linear_solver=ma27"],
    );
    assert_eq!(code, EXIT_INVALID, "{stderr}");
    // Ipopt's own words: it could not load MA27 from the HSL library (3.11
    // names MA27, 3.14 the library).
    assert!(stderr.to_lowercase().contains("hsl"), "{stderr}");
}

#[test]
fn ipopt_s_log_goes_to_stderr_and_json_stays_clean() {
    let (code, stdout, stderr) = plan_with(R1, &["--print-level", "3"]);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).expect("stdout is one JSON object");
    assert_eq!(v["status"], "solved");
    assert!(
        stderr.contains("Total number of variables"),
        "Ipopt's log is not on stderr: {stderr:.300}"
    );
}

#[test]
fn a_huge_line_that_does_not_parse_is_not_echoed_whole() {
    let junk = format!("{R1}\nname2 = {}\n", "x".repeat(100_000));
    let (code, _, stderr) = plan_with(&junk, &[]);
    assert_eq!(code, EXIT_INVALID, "{}", &stderr[..stderr.len().min(500)]);
    assert!(stderr.len() < 2000, "{} bytes of message", stderr.len());
}

/// A name with a newline or an ESC sequence is refused, and the message
/// shows them escaped: raw, a newline forged a server log line and an ESC
/// sequence reached the terminal.
#[test]
fn a_name_with_control_characters_is_refused_and_echoed_escaped() {
    let line = R1
        .lines()
        .find(|l| l.starts_with("name"))
        .expect("R1 has a name");
    for (toml_name, raw) in [
        (r#"name = "box\nINFO forged line""#, '\n'),
        (r#"name = "box\u001b[2J""#, '\u{1b}'),
    ] {
        let (code, _, stderr) = plan_with(&R1.replace(line, toml_name), &[]);
        assert_eq!(code, EXIT_INVALID, "{stderr}");
        assert!(stderr.contains("control characters"), "{stderr:?}");
        let message = stderr.trim_end_matches('\n');
        assert!(!message.contains(raw), "raw {raw:?} in {stderr:?}");
    }
}

/// Every numeric flag is checked against its range before anything runs:
/// exit 3, naming the flag (these were accepted: NaN reached Ipopt, a 1e6 N
/// push sank the object 8 m below the table, a 0 ms solve budget or a
/// 0-byte message limit made a server that refuses everything).
#[test]
fn numeric_flags_out_of_their_ranges_are_invalid_input() {
    let r1 = "scenarios/box_stick.toml";
    let cases: &[(&[&str], &str)] = &[
        (
            &["plan", "--scenario", r1, "--ipopt", "tol=nan"],
            "not a finite number",
        ),
        (&["mock-robot", "--push-force", "1e6"], "--push-force = 1e6"),
        (&["mock-robot", "--push-force", "1e308"], "--push-force"),
        (
            &["mock-robot", "--plant-mass-kg", "1e308"],
            "--plant-mass-kg",
        ),
        (&["mock-robot", "--tactile-hz", "1e9"], "--tactile-hz"),
        (&["sim", "--push-duration", "0"], "--push-duration = 0"),
        (&["serve", "--max-solve-ms", "0"], "--max-solve-ms = 0"),
        (
            &["serve", "--max-message-bytes", "0"],
            "--max-message-bytes = 0",
        ),
        (&["serve", "--workers", "0"], "--workers = 0"),
        (
            &["serve", "--max-connections", "0"],
            "--max-connections = 0",
        ),
    ];
    for (args, says) in cases {
        let out = Command::new(env!("CARGO_BIN_EXE_tactool"))
            .args(*args)
            .stdin(std::process::Stdio::null())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(EXIT_INVALID), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err:?} lacks {says:?}");
    }
}
