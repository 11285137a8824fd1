//! Tactile frames and the stiffness regression from marker flow to θ_S.
use tactool::tactile::{calibration_run, Calibration, GelModel, Noise, SlipRegression};

#[test]
fn frames_follow_the_grasp_rotation() {
    // Without noise a marker at r moves by (R(a) - I) r with a = θ_0 tanh(θ/θ_0):
    // for a marker 3 pitches right of the centre and θ = 0.1 rad, |u| = 2 sin(a/2) |r|.
    let gel = GelModel {
        noise: 0.0,
        ..GelModel::default()
    };
    let f = gel.frame(0.1, &mut Noise::new(1));
    let (nx, ny) = gel.grid;
    assert_eq!(f.displacement.len(), 2 * nx * ny);
    let i = (ny / 2) * nx + nx - 1; // middle row, last column: r = (3 pitch, 0)
    let r = 3.0 * gel.pitch;
    let a = gel.theta_0 * (0.1 / gel.theta_0).tanh();
    let u = f.displacement[i];
    assert!((u[0].hypot(u[1]) - 2.0 * (a / 2.0).sin() * r).abs() < 1e-15);
    // The gel stiffens: twice the rotation shears less than twice as much.
    let f2 = gel.frame(0.2, &mut Noise::new(1));
    let rest = gel.frame(0.0, &mut Noise::new(1));
    assert!(f2.flow_norm(&rest) < 2.0 * f.flow_norm(&rest));
    // The sense of rotation is read from the flow.
    assert_eq!(f.flow_rotation(&rest), 1.0);
    assert_eq!(
        gel.frame(-0.1, &mut Noise::new(1)).flow_rotation(&rest),
        -1.0
    );
}

#[test]
fn regression_fitted_on_one_run_predicts_another() {
    let gel = GelModel::default();
    // ±40°: where the gel (θ_0 = 1 rad) is clearly non-linear, tanh(0.7) = 0.60.
    let range = 40f64.to_radians();
    let train = calibration_run(&gel, 1, 300, range);
    let (model, fit) = SlipRegression::fit(&train, 5, 5).unwrap();
    // The gel is non-linear: cross-validation must prefer a curve, and a
    // straight line must explain the data worse.
    assert!(fit.degree >= 2, "degree {}", fit.degree);
    let (_, line) = SlipRegression::fit(&train, 1, 5).unwrap();
    assert!(
        fit.cv_rms_deg < 0.5 * line.cv_rms_deg,
        "{} vs {}",
        fit.cv_rms_deg,
        line.cv_rms_deg
    );

    // The bound: each marker coordinate has σ = 20 µm of noise; the flow norm
    // is a mean over 126 markers of a difference of two frames, so its noise
    // is about σ √2 / √126 = 2.5 µm. A marker sits 4.6 mm from its pad's
    // centre on average, so n changes by about 4.6 mm per radian of shear:
    // 2.5 µm / 4.6 mm = 5.5e-4 rad = 0.03°. Near θ_S = 0 the norm of noisy
    // flows is biased (a Rayleigh mean of ~35 µm, 0.45°); the fit takes that
    // floor off (next test), but within a few tenths of a degree of 0 what
    // is left of it still errs by up to ~0.2°. Hence rms < 0.25° over the run
    // and no error above 1°.
    let test = calibration_run(&gel, 2, 300, range);
    let check = model.evaluate(&test.samples);
    assert!(check.rms_deg < 0.25, "rms {}°", check.rms_deg);
    assert!(check.max_deg < 1.0, "max {}°", check.max_deg);
    assert!(check.r2 > 0.999);

    // Signed predictions from frames.
    let mut noise = Noise::new(9);
    let reference = gel.frame(0.0, &mut noise);
    for deg in [-12.0f64, -5.0, 3.0, 10.0] {
        let th = deg.to_radians();
        let p = model.predict(&gel.frame(th, &mut noise), &reference);
        assert!(
            (p - th).abs().to_degrees() < 0.5,
            "{deg}°: predicted {}°",
            p.to_degrees()
        );
    }

    // Saved and loaded, it predicts the same.
    let path = std::env::temp_dir().join(format!("tactool-regression-{}.json", std::process::id()));
    model.save(&path).unwrap();
    assert_eq!(SlipRegression::load(&path).unwrap(), model);
    // A model saved before the noise floor was kept loads with none:
    // |θ_S| = c_1 n / n_s = 0.5 · 0.2 mm / 1 mm.
    std::fs::write(&path, r#"{"coefficients": [0.5], "scale": 0.001}"#).unwrap();
    let old = SlipRegression::load(&path).unwrap();
    assert_eq!(old.noise_floor, 0.0);
    assert!((old.magnitude(2e-4) - 0.1).abs() < 1e-15);
    std::fs::remove_file(&path).ok();
}

#[test]
fn too_little_calibration_data_is_an_error() {
    let gel = GelModel::default();
    let few = calibration_run(&gel, 1, 10, 0.2);
    assert!(SlipRegression::fit(&few, 5, 5).is_err());
    let bad = Calibration {
        noise_floor: f64::NAN,
        ..calibration_run(&gel, 1, 300, 0.2)
    };
    let e = SlipRegression::fit(&bad, 5, 5).unwrap_err().to_string();
    assert!(e.contains("noise floor"), "{e}");
}

#[test]
fn the_noise_floor_comes_off_the_flow_norm() {
    let gel = GelModel::default();
    let run = calibration_run(&gel, 1, 300, 40f64.to_radians());
    // At rest each marker's flow is the difference of two noisy readings,
    // σ √2 per coordinate, whose norm has the Rayleigh mean σ √2 √(π/2) = σ √π.
    let rayleigh = gel.noise * std::f64::consts::PI.sqrt();
    assert!(
        (run.noise_floor / rayleigh - 1.0).abs() < 0.05,
        "floor {} m, Rayleigh mean {rayleigh} m",
        run.noise_floor
    );
    let (model, _) = SlipRegression::fit(&run, 5, 5).unwrap();
    let (blind, _) = SlipRegression::fit(
        &Calibration {
            noise_floor: 0.0,
            ..run.clone()
        },
        5,
        5,
    )
    .unwrap();
    // Frames at rest: the floor alone reads as the shear of a marker moved by
    // it, σ √π / 4.6 mm (mean distance to the centre) = 0.44°. With the floor
    // removed what is left is the norm's own noise, about 2.5 µm (see above):
    // at most about √(2 · 35 µm · 2.5 µm) = 13 µm, 0.17°.
    let mut noise = Noise::new(5);
    let reference = gel.frame(0.0, &mut noise);
    let mut mean_abs = |m: &SlipRegression| {
        (0..50)
            .map(|_| m.predict(&gel.frame(0.0, &mut noise), &reference).abs())
            .sum::<f64>()
            .to_degrees()
            / 50.0
    };
    let (with, without) = (mean_abs(&model), mean_abs(&blind));
    assert!(with < 0.2, "at rest, floor removed: |θ_S| {with}°");
    assert!(without > 0.3, "at rest, floor kept: |θ_S| {without}°");
    // Away from rest the floor changes little: 3° reads 3° either way.
    for m in [&model, &blind] {
        let p = m.predict(&gel.frame(3f64.to_radians(), &mut noise), &reference);
        assert!(
            (p.to_degrees() - 3.0).abs() < 0.2,
            "3°: {}°",
            p.to_degrees()
        );
    }
}

/// `tactool calibrate --data FILE` fits another robot's calibration run:
/// samples on the line |θ_S| = flow / 4 mm (no noise floor) give a degree-1
/// fit that reads 0.1 rad from a 0.4 mm flow, and a file that is not a run
/// is refused as invalid input naming the flag.
#[test]
fn calibrate_fits_another_robots_run_from_a_file() {
    let dir = std::env::temp_dir().join(format!("tactool-caldata-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let line = |i: usize| {
        let th = -0.2 + 0.4 * (i as f64 + 0.5) / 100.0;
        [4e-3 * th.abs(), th]
    };
    let run = serde_json::json!({
        "samples": (0..100).map(line).collect::<Vec<_>>(),
        "noise_floor": 0.0,
        "check": (0..100).map(line).collect::<Vec<_>>(),
    });
    let (data, model) = (dir.join("run.json"), dir.join("model.json"));
    std::fs::write(&data, run.to_string()).unwrap();
    let tactool = |args: &[&std::ffi::OsStr]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_tactool"))
            .arg("calibrate")
            .args(args)
            .output()
            .unwrap()
    };
    let out = tactool(&[
        "--data".as_ref(),
        data.as_os_str(),
        "--out".as_ref(),
        model.as_os_str(),
        "--json".as_ref(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["fit"]["rms_deg"].as_f64().unwrap() < 1e-6, "{v}");
    let fitted = SlipRegression::load(&model).unwrap();
    assert!((fitted.magnitude(4e-4) - 0.1).abs() < 1e-9);
    std::fs::write(&data, r#"{"samples": 5}"#).unwrap();
    let out = tactool(&[
        "--data".as_ref(),
        data.as_os_str(),
        "--out".as_ref(),
        model.as_os_str(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(
        err.contains("--data") && err.contains("not a calibration run"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
