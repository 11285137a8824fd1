//! The physical range of every numeric input, in one table. A value outside
//! its range is no tabletop pivoting task: it is refused with the field named
//! before any solve, whether it came from a scenario file, the CLI or a gRPC
//! request (finite but absurd values, such as 1e308, otherwise reach Ipopt
//! and hold a worker for seconds). `docs/USAGE.md`'s "Input ranges" table is this one
//! (`tests/docs.rs` keeps the two equal).
use super::ScenarioError;

/// A value outside its range (or not finite), with the field it came in.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field} = {value}: {reason}")]
pub struct OutOfRange {
    pub field: String,
    pub value: String,
    pub reason: String,
}

impl From<OutOfRange> for ScenarioError {
    fn from(e: OutOfRange) -> Self {
        ScenarioError::Invalid {
            field: e.field,
            value: e.value,
            reason: e.reason,
        }
    }
}

/// One quantity's closed range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limit {
    /// What it is, in words.
    pub what: &'static str,
    /// The fields it applies to, as the API names them.
    pub fields: &'static str,
    pub lo: f64,
    pub hi: f64,
    pub unit: &'static str,
}

impl Limit {
    /// `what` in words, applying to `fields`, within [lo, hi] `unit` (what
    /// every settings table below and beside this one builds its ranges with).
    pub const fn new(
        what: &'static str,
        fields: &'static str,
        lo: f64,
        hi: f64,
        unit: &'static str,
    ) -> Self {
        Self {
            what,
            fields,
            lo,
            hi,
            unit,
        }
    }
}

/// Coordinates (of the object's vertices, its centre of mass, A's position,
/// the tool's contact point and centre of mass): within a metre of the
/// origin.
pub const LENGTH: Limit = Limit {
    what: "coordinates",
    fields: "object.polygon, object.com, object.p_a, tool.tip, tool.com",
    lo: -1.0,
    hi: 1.0,
    unit: "m",
};
pub const OBJECT_MASS: Limit = Limit {
    what: "object mass",
    fields: "object.mass",
    lo: 1e-3,
    hi: 100.0,
    unit: "kg",
};
pub const TOOL_MASS: Limit = Limit {
    what: "tool mass",
    fields: "tool.mass",
    lo: 1e-3,
    hi: 20.0,
    unit: "kg",
};
pub const FRICTION: Limit = Limit {
    what: "friction",
    fields: "friction.mu_a, friction.mu_b, friction.mu_c",
    lo: 1e-3,
    hi: 5.0,
    unit: "",
};
pub const GRAVITY: Limit = Limit {
    what: "gravity",
    fields: "g",
    lo: 0.1,
    hi: 100.0,
    unit: "m/s²",
};
/// Angles: start, goal, bounds, φ_V, and the MPC's x̂ and reference.
pub const ANGLE: Limit = Limit {
    what: "angles",
    fields: "task.start, task.goal, bounds.theta_*, object.phi_v, x_hat, reference, plan_theta_o",
    lo: -std::f64::consts::TAU,
    hi: std::f64::consts::TAU,
    unit: "rad",
};
pub const RATE: Limit = Limit {
    what: "rate limits",
    fields: "task.rate",
    lo: 1e-6,
    hi: std::f64::consts::PI,
    unit: "rad/knot",
};
pub const DT: Limit = Limit {
    what: "knot time",
    fields: "task.dt",
    lo: 1e-3,
    hi: 10.0,
    unit: "s",
};
pub const F_MAX: Limit = Limit {
    what: "force limit",
    fields: "bounds.f_max",
    lo: 1e-3,
    hi: 1e3,
    unit: "N",
};
pub const WEIGHT: Limit = Limit {
    what: "weights",
    fields: "weights.q, weights.r",
    lo: 0.0,
    hi: 1e6,
    unit: "",
};
/// ρ = tan of the vertex cone's half-angle (100: 89.4°).
pub const RHO: Limit = Limit {
    what: "vertex cone ρ",
    fields: "object.rho",
    lo: 1e-3,
    hi: 100.0,
    unit: "",
};
/// A warm start's primal values and multipliers.
pub const WARM: Limit = Limit {
    what: "warm start",
    fields: "warm_start.x, warm_start.z_l, warm_start.z_u, warm_start.lambda",
    lo: -1e9,
    hi: 1e9,
    unit: "",
};
/// The MPC's grasp term (off MODEL.md; `MpcStep::grasp_weight`).
pub const GRASP_WEIGHT: Limit = Limit {
    what: "MPC grasp weight",
    fields: "grasp_weight",
    lo: 0.0,
    hi: 1e3,
    unit: "",
};
/// The closest two vertices of a polygon may be (m).
pub const MIN_VERTEX_GAP: f64 = 1e-4;
/// The longest scenario name (characters).
pub const MAX_NAME: usize = 256;
/// The most a scenario or settings file may hold (bytes).
pub const MAX_FILE_BYTES: u64 = 1 << 20;

/// A text file a user names: a regular file of at most
/// [`MAX_FILE_BYTES`], read with that limit (a device such as /dev/zero
/// would read without end, a FIFO would block).
pub fn read_file(path: &std::path::Path) -> std::io::Result<String> {
    use std::io::Read;
    if !std::fs::metadata(path)?.is_file() {
        return Err(std::io::Error::other("not a regular file"));
    }
    let mut text = String::new();
    std::fs::File::open(path)?
        .take(MAX_FILE_BYTES + 1)
        .read_to_string(&mut text)?;
    if text.len() as u64 > MAX_FILE_BYTES {
        return Err(std::io::Error::other(format!(
            "larger than {MAX_FILE_BYTES} bytes"
        )));
    }
    Ok(text)
}

/// The most characters of user input an error message repeats.
pub const MAX_ECHO: usize = 64;

/// Every range, in `docs/USAGE.md`'s order.
pub const ALL: [Limit; 13] = [
    LENGTH,
    OBJECT_MASS,
    TOOL_MASS,
    FRICTION,
    GRAVITY,
    ANGLE,
    RATE,
    DT,
    F_MAX,
    WEIGHT,
    RHO,
    WARM,
    GRASP_WEIGHT,
];

impl Limit {
    /// `field = v` if `v` is within the range; the error names the field.
    pub fn check(&self, field: &str, v: f64) -> Result<f64, OutOfRange> {
        if self.admits(v) {
            return Ok(v);
        }
        if !v.is_finite() {
            return Err(invalid(field, show(v), "must be a finite number"));
        }
        Err(invalid(
            field,
            show(v),
            &format!("must be in {}", self.range()),
        ))
    }

    /// `v` is finite and within the range.
    fn admits(&self, v: f64) -> bool {
        v.is_finite() && v >= self.lo && v <= self.hi
    }

    /// Every value of `vs` (field `field[i]`).
    pub fn check_all(&self, field: &str, vs: &[f64]) -> Result<(), OutOfRange> {
        // The field's name is formatted only for the value that fails (an
        // MPC step checks a warm start of 1449 values).
        match vs.iter().position(|&v| !self.admits(v)) {
            Some(i) => self.check(&format!("{field}[{i}]"), vs[i]).map(|_| ()),
            None => Ok(()),
        }
    }

    /// "[lo, hi] unit".
    pub fn range(&self) -> String {
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        format!("[{}, {}]{unit}", show(self.lo), show(self.hi))
    }
}

/// `docs/USAGE.md`'s table of ranges (rows `| what | fields | range |`).
pub fn table() -> String {
    ALL.iter()
        .map(|l| format!("| {} | {} | {} |\n", l.what, l.fields, l.range()))
        .collect()
}

fn invalid(field: &str, value: String, reason: &str) -> OutOfRange {
    OutOfRange {
        field: field.to_owned(),
        value,
        reason: reason.to_owned(),
    }
}

/// A number as a short string: 1e308 is "1e308", not 309 digits.
pub fn show(v: f64) -> String {
    if v != 0.0 && v.is_finite() && (v.abs() >= 1e6 || v.abs() < 1e-4) {
        format!("{v:e}")
    } else if v.abs() == std::f64::consts::TAU {
        format!("{}2π", if v < 0.0 { "-" } else { "" })
    } else if v == std::f64::consts::PI {
        "π".into()
    } else {
        format!("{v}")
    }
}

/// At most [`MAX_ECHO`] characters of `s`, marked when cut.
pub fn echo(s: &str) -> String {
    match s.char_indices().nth(MAX_ECHO) {
        None => printable(s),
        Some((i, _)) => format!("{}… ({} characters)", printable(&s[..i]), s.chars().count()),
    }
}

/// `s` with its control characters escaped (`\n`, `\u{1b}`): what a log
/// line or a terminal may be shown of a text a user sent (a raw newline
/// forged a server log line, an ESC sequence reached the terminal).
pub fn printable(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_control() {
                c.escape_default().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn show_keeps_numbers_short() {
        assert_eq!(show(1e308), "1e308");
        assert_eq!(show(-2.5e-7), "-2.5e-7");
        assert_eq!(show(0.25), "0.25");
        assert_eq!(show(f64::NAN), "NaN");
        assert_eq!(show(-std::f64::consts::TAU), "-2π");
    }

    #[test]
    fn check_names_the_field_and_the_range() {
        let e = OBJECT_MASS
            .check("object.mass", 1e308)
            .unwrap_err()
            .to_string();
        assert_eq!(e, "object.mass = 1e308: must be in [0.001, 100] kg");
        let e = ANGLE
            .check("x_hat[1]", f64::INFINITY)
            .unwrap_err()
            .to_string();
        assert!(e.contains("x_hat[1] = inf: must be a finite number"), "{e}");
        assert_eq!(OBJECT_MASS.check("object.mass", 100.0).unwrap(), 100.0);
        let e = LENGTH
            .check_all("tool.tip", &[0.1, -1.5])
            .unwrap_err()
            .to_string();
        assert!(e.contains("tool.tip[1] = -1.5"), "{e}");
        // The first bad value is named, NaN included; the range's ends pass.
        let e = ANGLE
            .check_all("reference", &[0.0, f64::NAN, 1e9])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("reference[1] = NaN: must be a finite number"),
            "{e}"
        );
        assert!(ANGLE.check_all("reference", &[ANGLE.lo, ANGLE.hi]).is_ok());
    }

    #[test]
    fn printable_escapes_control_characters_only() {
        assert_eq!(printable("a\nb\u{1b}[2J θ"), "a\\nb\\u{1b}[2J θ");
        assert_eq!(echo("x\ry"), "x\\ry");
    }

    #[test]
    fn echo_cuts_long_input() {
        assert_eq!(echo("box"), "box");
        let long = "x".repeat(100_000);
        let e = echo(&long);
        assert!(e.len() < 100, "{e}");
        assert!(e.ends_with("(100000 characters)"));
        // Cut on a character boundary.
        let wide = "θ".repeat(70);
        assert!(echo(&wide).starts_with(&"θ".repeat(64)));
    }
}
