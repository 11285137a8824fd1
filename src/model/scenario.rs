//! Scenario files (TOML): the parameters of MODEL.md, validated before any solve.
//!
//! Angles are given in degrees in files (`*_deg`) and held in radians here;
//! validation errors name the field without the unit suffix (`task.goal`,
//! as in the gRPC API) and give angles in both units.
//! `object`, `tool` and `friction` may be inline tables or the name of an
//! entry of the embedded library (`scenarios/library.toml`).
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The reference scenario R1 "box-stick", embedded in the binary.
pub const R1_TOML: &str = include_str!("../../scenarios/box_stick.toml");
/// The library of objects, tools and surfaces, embedded in the binary.
pub const LIBRARY_TOML: &str = include_str!("../../scenarios/library.toml");
/// The longest horizon accepted (knots after the start).
pub const MAX_HORIZON: usize = 2000;

#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("cannot read scenario {path}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("scenario {origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("invalid scenario: {field} = {value}: {reason}")]
    Invalid {
        field: String,
        value: String,
        reason: String,
    },
    #[error("unknown {kind} {name:?} (the library has: {known})")]
    Unknown {
        kind: &'static str,
        name: String,
        known: String,
    },
}

/// An angle as "0.349066 rad (20°)": files use degrees, the API radians.
fn angle(v: f64) -> String {
    let trim = |x: f64, d: i32| {
        let p = 10f64.powi(d);
        (x * p).round() / p
    };
    format!("{} rad ({}°)", trim(v, 6), trim(v.to_degrees(), 4))
}

fn invalid(field: &str, value: impl std::fmt::Display, reason: &str) -> ScenarioError {
    ScenarioError::Invalid {
        field: field.to_owned(),
        value: value.to_string(),
        reason: reason.to_owned(),
    }
}

/// The object O: a polygon pivoting about vertex A, pushed at vertex B.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// Vertices (counter-clockwise) as the object rests at θ_O = 0, in W axes.
    pub polygon: Vec<[f64; 2]>,
    /// Index of the pivot vertex A.
    pub pivot: usize,
    /// Index of the contact vertex B.
    pub contact: usize,
    /// Centre of mass, same axes as `polygon`.
    pub com: [f64; 2],
    pub mass: f64,
    /// World position of A (default (0, 0)).
    #[serde(default)]
    pub p_a: [f64; 2],
    /// Vertex-cone frame angle φ_V; default: derived from the polygon.
    pub phi_v_deg: Option<f64>,
    /// Tangent of the vertex cone's half-angle ρ; default: from the polygon.
    pub rho: Option<f64>,
}

/// The tool T in its frame (origin S, y-axis the contact face's normal).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ToolSpec {
    /// ^T r_B: the contact point on the tool face.
    pub tip: [f64; 2],
    /// ^T r_T: the tool's centre of mass.
    pub com: [f64; 2],
    pub mass: f64,
}

/// Friction coefficients of contacts A (table), B (tool-object), C (pads).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Friction {
    pub mu_a: f64,
    pub mu_b: f64,
    pub mu_c: f64,
}

/// A library entry's name or an inline table.
#[derive(Debug, Clone)]
enum Named<T> {
    Name(String),
    Inline(T),
}

// Hand-written rather than `untagged`, so that an inline table's own error
// ("missing field `mass`") reaches the user.
impl<'de, T: serde::de::DeserializeOwned> Deserialize<'de> for Named<T> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        match toml::Value::deserialize(d)? {
            toml::Value::String(s) => Ok(Named::Name(s)),
            v => T::deserialize(v)
                .map(Named::Inline)
                .map_err(serde::de::Error::custom),
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TaskFile {
    start_deg: [f64; 3],
    goal_deg: f64,
    horizon: usize,
    rate_deg: [f64; 3],
    #[serde(default = "default_dt")]
    dt: f64,
}

fn default_dt() -> f64 {
    ScenarioSpec::DEFAULT_DT
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BoundsFile {
    theta_o_deg: [f64; 2],
    theta_t_deg: [f64; 2],
    theta_g_deg: [f64; 2],
    f_max: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WeightsFile {
    q: [f64; 3],
    r: [f64; 2],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    name: String,
    #[serde(default = "default_g")]
    g: f64,
    object: Named<ObjectSpec>,
    tool: Named<ToolSpec>,
    friction: Named<Friction>,
    task: TaskFile,
    bounds: BoundsFile,
    weights: WeightsFile,
}

fn default_g() -> f64 {
    ScenarioSpec::DEFAULT_G
}

impl ScenarioFile {
    /// The file's values in SI units and radians, its library names resolved.
    fn into_spec(self, lib: &Library) -> Result<ScenarioSpec, ScenarioError> {
        let rad = f64::to_radians;
        let (task, bounds) = (self.task, self.bounds);
        Ok(ScenarioSpec {
            name: self.name,
            g: self.g,
            object: resolve(self.object, "object", &lib.objects)?,
            tool: resolve(self.tool, "tool", &lib.tools)?,
            friction: resolve(self.friction, "friction (surface)", &lib.surfaces)?,
            start: task.start_deg.map(rad),
            goal: rad(task.goal_deg),
            horizon: task.horizon,
            rate: task.rate_deg.map(rad),
            dt: task.dt,
            bounds: [bounds.theta_o_deg, bounds.theta_t_deg, bounds.theta_g_deg].map(|[lo, hi]| {
                Range {
                    lo: rad(lo),
                    hi: rad(hi),
                }
            }),
            f_max: bounds.f_max,
            q: self.weights.q,
            r: self.weights.r,
        })
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct LibraryFile {
    object: std::collections::BTreeMap<String, ObjectSpec>,
    tool: std::collections::BTreeMap<String, ToolSpec>,
    surface: std::collections::BTreeMap<String, Friction>,
}

/// The embedded library of objects, tools and surfaces (friction sets).
pub struct Library {
    pub objects: std::collections::BTreeMap<String, ObjectSpec>,
    pub tools: std::collections::BTreeMap<String, ToolSpec>,
    pub surfaces: std::collections::BTreeMap<String, Friction>,
}

impl Library {
    pub fn embedded() -> Result<Self, ScenarioError> {
        let f: LibraryFile = toml::from_str(LIBRARY_TOML).map_err(|e| ScenarioError::Parse {
            origin: "library.toml".into(),
            message: e.to_string(),
        })?;
        Ok(Self {
            objects: f.object,
            tools: f.tool,
            surfaces: f.surface,
        })
    }
}

fn resolve<T: Clone>(
    n: Named<T>,
    kind: &'static str,
    lib: &std::collections::BTreeMap<String, T>,
) -> Result<T, ScenarioError> {
    match n {
        Named::Inline(t) => Ok(t),
        Named::Name(name) => lib
            .get(&name)
            .cloned()
            .ok_or_else(|| ScenarioError::Unknown {
                kind,
                known: lib.keys().cloned().collect::<Vec<_>>().join(", "),
                name,
            }),
    }
}

/// Lower and upper bounds of one quantity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Range {
    pub lo: f64,
    pub hi: f64,
}

/// Every quantity of MODEL.md in SI units and radians: what a scenario file
/// (after its degrees and library names are resolved) and the gRPC API give.
/// Plain data; [`Scenario::try_from`] checks it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    pub name: String,
    /// Gravity (m/s²; files and requests default to [`Self::DEFAULT_G`]).
    pub g: f64,
    pub object: ObjectSpec,
    pub tool: ToolSpec,
    pub friction: Friction,
    /// x_s = (θ_O, θ_T, θ_G) at the start.
    pub start: [f64; 3],
    /// θ_{O,g}.
    pub goal: f64,
    /// N: knots after the start (1..=[`MAX_HORIZON`]).
    pub horizon: usize,
    /// Δ per knot for (θ_O, θ_T, θ_G).
    pub rate: [f64; 3],
    /// Seconds per knot (the robot's pace; the model is quasi-static;
    /// default [`Self::DEFAULT_DT`]).
    pub dt: f64,
    /// Bounds for θ_O, θ_T, θ_G.
    pub bounds: [Range; 3],
    pub f_max: f64,
    /// Q = diag(q), R = diag(r).
    pub q: [f64; 3],
    pub r: [f64; 2],
}

impl ScenarioSpec {
    pub const DEFAULT_G: f64 = 9.81;
    pub const DEFAULT_DT: f64 = 0.1;
}

/// A checked scenario: a [`ScenarioSpec`] that passed [`Scenario::try_from`]
/// (its only constructor), with the object's frame derived from the polygon.
/// Reads as its spec (`Deref`); changing it means a new spec and a new check.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    spec: ScenarioSpec,
    r_b_o: [f64; 2],
    r_o_o: [f64; 2],
    phi_v: f64,
    rho: f64,
}

impl std::ops::Deref for Scenario {
    type Target = ScenarioSpec;
    fn deref(&self) -> &ScenarioSpec {
        &self.spec
    }
}

impl TryFrom<ScenarioSpec> for Scenario {
    type Error = ScenarioError;

    /// Checks every value (the error names the field and the value) and
    /// derives ^O r_B, ^O r_O and the vertex cone from the polygon.
    fn try_from(spec: ScenarioSpec) -> Result<Self, ScenarioError> {
        validate_object(&spec.object)?;
        let o = &spec.object;
        let a = o.polygon[o.pivot];
        let b = o.polygon[o.contact];
        let (phi, rho) = vertex_cone(&o.polygon, o.contact);
        let sc = Self {
            r_b_o: [b[0] - a[0], b[1] - a[1]],
            r_o_o: [o.com[0] - a[0], o.com[1] - a[1]],
            phi_v: o.phi_v_deg.map(f64::to_radians).unwrap_or(phi),
            rho: o.rho.unwrap_or(rho),
            spec,
        };
        sc.validate()?;
        Ok(sc)
    }
}

impl Scenario {
    /// The reference scenario R1.
    pub fn r1() -> Result<Self, ScenarioError> {
        Self::from_toml(R1_TOML, "box_stick.toml (embedded)")
    }

    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        let f: ScenarioFile = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            origin: origin.to_owned(),
            message: e.to_string(),
        })?;
        Self::try_from(f.into_spec(&Library::embedded()?)?)
    }

    pub fn spec(&self) -> &ScenarioSpec {
        &self.spec
    }

    /// ^O r_B: B in the object frame (origin A).
    pub fn r_b_o(&self) -> [f64; 2] {
        self.r_b_o
    }
    /// ^O r_O: the object's centre of mass in its frame.
    pub fn r_o_o(&self) -> [f64; 2] {
        self.r_o_o
    }
    /// The vertex cone's frame angle φ_V.
    pub fn phi_v(&self) -> f64 {
        self.phi_v
    }
    /// The vertex cone's ρ (tan of its half-angle).
    pub fn rho(&self) -> f64 {
        self.rho
    }

    /// The same scenario with parts swapped for library entries, checked.
    pub fn with_parts(
        self,
        object: Option<&str>,
        tool: Option<&str>,
        surface: Option<&str>,
    ) -> Result<Self, ScenarioError> {
        let lib = Library::embedded()?;
        let mut spec = self.spec;
        if let Some(o) = object {
            spec.object = resolve(Named::Name(o.to_owned()), "object", &lib.objects)?;
        }
        if let Some(t) = tool {
            spec.tool = resolve(Named::Name(t.to_owned()), "tool", &lib.tools)?;
        }
        if let Some(s) = surface {
            spec.friction = resolve(Named::Name(s.to_owned()), "surface", &lib.surfaces)?;
        }
        let parts: Vec<&str> = [object, tool, surface].into_iter().flatten().collect();
        if !parts.is_empty() {
            spec.name = format!("{} [{}]", spec.name, parts.join(", "));
        }
        Self::try_from(spec)
    }

    /// Checks every value; the error names the field and the value.
    fn validate(&self) -> Result<(), ScenarioError> {
        let finite = |field: &str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(invalid(field, v, "must be a finite number"))
            }
        };
        let positive = |field: &str, v: f64| {
            finite(field, v)?;
            if v > 0.0 {
                Ok(())
            } else {
                Err(invalid(field, v, "must be > 0"))
            }
        };
        validate_object(&self.object)?;
        positive("g", self.g)?;
        self.tool
            .tip
            .iter()
            .try_for_each(|&v| finite("tool.tip", v))?;
        self.tool
            .com
            .iter()
            .try_for_each(|&v| finite("tool.com", v))?;
        positive("tool.mass", self.tool.mass)?;
        if self.tool.tip[0].hypot(self.tool.tip[1]) <= 0.0 {
            return Err(invalid(
                "tool.tip",
                "[0, 0]",
                "the contact point cannot be the grasp centre",
            ));
        }
        positive("friction.mu_a", self.friction.mu_a)?;
        positive("friction.mu_b", self.friction.mu_b)?;
        positive("friction.mu_c", self.friction.mu_c)?;
        finite("object.phi_v", self.phi_v)?;
        positive("object.rho", self.rho)?;
        positive("task.dt", self.dt)?;
        if self.horizon == 0 || self.horizon > MAX_HORIZON {
            return Err(invalid(
                "task.horizon",
                self.horizon,
                &format!("must be in 1..={MAX_HORIZON}"),
            ));
        }
        for (i, name) in ["theta_o", "theta_t", "theta_g"].iter().enumerate() {
            positive(&format!("task.rate.{name}"), self.rate[i])?;
            let r = self.bounds[i];
            let field = format!("bounds.{name}");
            finite(&field, r.lo)?;
            finite(&field, r.hi)?;
            if r.lo >= r.hi {
                return Err(invalid(
                    &field,
                    format!("[{}, {}]", angle(r.lo), angle(r.hi)),
                    "lower bound must be below upper",
                ));
            }
            let s = self.start[i];
            finite(&format!("task.start.{name}"), s)?;
            if s < r.lo || s > r.hi {
                return Err(invalid(
                    &format!("task.start.{name}"),
                    angle(s),
                    &format!("outside {field} [{}, {}]", angle(r.lo), angle(r.hi)),
                ));
            }
            let q = self.q[i];
            finite(&format!("weights.q.{name}"), q)?;
            if q < 0.0 {
                return Err(invalid(&format!("weights.q.{name}"), q, "must be >= 0"));
            }
        }
        for (name, &r) in ["x", "y"].iter().zip(&self.r) {
            finite(&format!("weights.r.{name}"), r)?;
            if r < 0.0 {
                return Err(invalid(&format!("weights.r.{name}"), r, "must be >= 0"));
            }
        }
        finite("task.goal", self.goal)?;
        let b = self.bounds[0];
        if self.goal < b.lo || self.goal > b.hi {
            return Err(invalid(
                "task.goal",
                angle(self.goal),
                &format!("outside bounds.theta_o [{}, {}]", angle(b.lo), angle(b.hi)),
            ));
        }
        positive("bounds.f_max", self.f_max)?;
        Ok(())
    }

    /// The same scenario with another horizon, checked.
    pub fn with_horizon(self, horizon: usize) -> Result<Self, ScenarioError> {
        Self::try_from(ScenarioSpec {
            horizon,
            ..self.spec
        })
    }

    /// The same scenario with another goal θ_{O,g} (degrees), checked.
    pub fn with_goal_deg(self, goal_deg: f64) -> Result<Self, ScenarioError> {
        self.with_goal(goal_deg.to_radians())
    }

    /// The same scenario with another goal θ_{O,g} (radians), checked.
    pub fn with_goal(self, goal: f64) -> Result<Self, ScenarioError> {
        Self::try_from(ScenarioSpec { goal, ..self.spec })
    }
}

/// Checks an object on its own (before its frame is derived from it).
pub fn validate_object(o: &ObjectSpec) -> Result<(), ScenarioError> {
    let n = o.polygon.len();
    if n < 3 {
        return Err(invalid(
            "object.polygon",
            format!("{n} vertices"),
            "needs at least 3 vertices",
        ));
    }
    for (i, v) in o.polygon.iter().enumerate() {
        if !(v[0].is_finite() && v[1].is_finite()) {
            return Err(invalid(
                &format!("object.polygon[{i}]"),
                format!("{v:?}"),
                "must be finite",
            ));
        }
    }
    let area2: f64 = (0..n)
        .map(|i| {
            let (a, b) = (o.polygon[i], o.polygon[(i + 1) % n]);
            a[0] * b[1] - a[1] * b[0]
        })
        .sum();
    if area2 <= 0.0 {
        return Err(invalid(
            "object.polygon",
            format!("signed area {}", area2 / 2.0),
            "vertices must be counter-clockwise with non-zero area",
        ));
    }
    if o.pivot >= n {
        return Err(invalid(
            "object.pivot",
            o.pivot,
            &format!("must index the polygon (0..{n})"),
        ));
    }
    if o.contact >= n || o.contact == o.pivot {
        return Err(invalid(
            "object.contact",
            o.contact,
            "must index the polygon and differ from the pivot",
        ));
    }
    if !(o.com[0].is_finite() && o.com[1].is_finite()) {
        return Err(invalid(
            "object.com",
            format!("{:?}", o.com),
            "must be finite",
        ));
    }
    if !(o.p_a[0].is_finite() && o.p_a[1].is_finite()) {
        return Err(invalid(
            "object.p_a",
            format!("{:?}", o.p_a),
            "must be finite",
        ));
    }
    if !(o.mass.is_finite() && o.mass > 0.0) {
        return Err(invalid("object.mass", o.mass, "must be > 0"));
    }
    if let Some(r) = o.rho {
        if !(r.is_finite() && r > 0.0) {
            return Err(invalid("object.rho", r, "must be > 0"));
        }
    }
    Ok(())
}

/// The vertex cone at polygon vertex `i` (counter-clockwise polygon): the
/// frame angle φ_V whose y-axis bisects the inward directions at the vertex,
/// and ρ = tan of the half-angle, (π - interior angle)/2.
pub fn vertex_cone(poly: &[[f64; 2]], i: usize) -> (f64, f64) {
    let n = poly.len();
    let (p, v, q) = (poly[(i + n - 1) % n], poly[i], poly[(i + 1) % n]);
    // Outward normals of the two edges meeting at v (CCW: normal = (dy, -dx)).
    let unit = |a: [f64; 2], b: [f64; 2]| {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let l = dx.hypot(dy);
        [dy / l, -dx / l]
    };
    let (n1, n2) = (unit(p, v), unit(v, q));
    let bis = [-(n1[0] + n2[0]), -(n1[1] + n2[1])];
    let half = 0.5 * (n1[0] * n2[0] + n1[1] * n2[1]).clamp(-1.0, 1.0).acos();
    // Frame angle a has y-axis (-sin a, cos a) = bis / |bis|.
    let phi = (-bis[0]).atan2(bis[1]);
    (phi.rem_euclid(std::f64::consts::TAU), half.tan())
}
