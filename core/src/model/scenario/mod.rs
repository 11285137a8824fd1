//! Scenario files (TOML): the parameters of MODEL.md, validated before any solve.
//!
//! Angles are given in degrees in files (`*_deg`) and held in radians here;
//! validation errors name the field without the unit suffix (`task.goal`,
//! as in the gRPC API) and give angles in both units.
//! `object`, `tool` and `friction` may be inline tables or the name of an
//! entry of the embedded library (`scenarios/library.toml`).
use crate::model::State;
mod file;
pub mod pivots;
mod polygon;

pub use file::Library;
pub use polygon::{validate_object, vertex_cone};

use super::limits;
use pivots::Pivot;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The reference scenario R1 "box-stick", embedded in the binary.
pub const R1_TOML: &str = include_str!("../../../../scenarios/box_stick.toml");
/// The library of objects, tools and surfaces, embedded in the binary.
pub const LIBRARY_TOML: &str = include_str!("../../../../scenarios/library.toml");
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

/// An array of exactly N numbers: serde's own `[f64; N]` ignores extra
/// elements of a TOML array (`[0, 135, 135, "junk"]` read as three).
fn exact<'de, D: serde::Deserializer<'de>, const N: usize>(d: D) -> Result<[f64; N], D::Error> {
    let v: Vec<f64> = Vec::deserialize(d)?;
    let n = v.len();
    v.try_into().map_err(|_| {
        serde::de::Error::invalid_length(n, &format!("an array of {N} numbers").as_str())
    })
}

/// A list of points, each exactly `[x, y]`.
fn exact_points<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<[f64; 2]>, D::Error> {
    let v: Vec<Vec<f64>> = Vec::deserialize(d)?;
    v.into_iter()
        .enumerate()
        .map(|(i, p)| {
            let n = p.len();
            p.try_into().map_err(|_| {
                serde::de::Error::invalid_length(
                    n,
                    &format!("point {i} as [x, y] (2 numbers)").as_str(),
                )
            })
        })
        .collect()
}

/// The object O: a polygon pivoting about vertex A, pushed at vertex B.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// Vertices (counter-clockwise) as the object rests at θ_O = 0, in W axes.
    #[serde(deserialize_with = "exact_points")]
    pub polygon: Vec<[f64; 2]>,
    /// Index of the pivot vertex A.
    pub pivot: usize,
    /// Index of the contact vertex B.
    pub contact: usize,
    /// Centre of mass, same axes as `polygon`.
    #[serde(deserialize_with = "exact")]
    pub com: [f64; 2],
    pub mass: f64,
    /// World position of A (default (0, 0)).
    #[serde(default, deserialize_with = "exact")]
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
    #[serde(deserialize_with = "exact")]
    pub tip: [f64; 2],
    /// ^T r_T: the tool's centre of mass.
    #[serde(deserialize_with = "exact")]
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
    pub start: State,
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
    /// The pivot sequence from the start to the goal ([`super::pivots`]);
    /// MODEL.md's single pivot when the object never hands it over, or when
    /// the polygon does not rest on the table as a sequence needs (MODEL.md
    /// itself knows no table).
    pivots: Vec<Pivot>,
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
        let pivots = pivots::sequence(o, spec.start.theta_o, spec.goal).unwrap_or_else(|_| {
            vec![Pivot {
                vertex: o.pivot,
                p_a: o.p_a,
                from: spec.start.theta_o,
                to: spec.goal,
            }]
        });
        let sc = Self {
            pivots,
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
        let text = limits::read_file(path).map_err(|source| ScenarioError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        let f: file::ScenarioFile = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            origin: origin.to_owned(),
            // toml quotes the offending line: bounded, as every echo.
            message: e
                .to_string()
                .lines()
                .map(limits::echo)
                .collect::<Vec<_>>()
                .join("\n"),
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

    /// The pivot sequence from the start to the goal (one segment unless
    /// the object hands its pivot over to another vertex on the way).
    pub fn pivots(&self) -> &[Pivot] {
        &self.pivots
    }

    /// The scenario of segment `i` of [`Self::pivots`]: the object turning
    /// about that segment's vertex from `start` to the segment's end, over
    /// `horizon` knots, θ_O bounded to the segment (beyond it another
    /// vertex would be in the table). Its own sequence is that one segment.
    pub fn segment(&self, i: usize, start: State, horizon: usize) -> Result<Self, ScenarioError> {
        let p = self.pivots.get(i).ok_or_else(|| {
            invalid(
                "segment",
                i,
                &format!("the pivot sequence has {}", self.pivots.len()),
            )
        })?;
        let mut spec = self.spec.clone();
        spec.object = pivots::object_on(&spec.object, p);
        let b = &mut spec.bounds[0];
        (b.lo, b.hi) = (b.lo.max(p.from.min(p.to)), b.hi.min(p.from.max(p.to)));
        // A start from a solve may sit a rounding error outside its bounds.
        spec.start = start.clamped(&spec.bounds);
        (spec.goal, spec.horizon) = (p.to, horizon);
        let mut sc = Self::try_from(spec)?;
        sc.pivots = vec![*p];
        Ok(sc)
    }

    /// The scenario of the segment θ_O is on (itself when it has one).
    pub fn segment_at(&self, theta_o: f64) -> Result<Self, ScenarioError> {
        self.segment_for(pivots::segment_at(&self.pivots, theta_o), theta_o)
    }

    /// Segment `i`'s scenario for a controller at θ_O (itself when the
    /// object has one pivot): what its MPC solves and its estimator fits.
    /// Its θ_O bounds reach [`pivots::SLACK`] past the segment's ends (within
    /// the scenario's): an estimate near a hand-over is that uncertain, and
    /// the plant, not a bound, stops the object at the table.
    pub fn segment_for(&self, i: usize, theta_o: f64) -> Result<Self, ScenarioError> {
        if self.pivots.len() == 1 {
            return Ok(self.clone());
        }
        let mut sc = self.segment(i, self.start.with_theta_o(theta_o), self.horizon)?;
        let (b, all) = (&mut sc.spec.bounds[0], self.spec.bounds[0]);
        (b.lo, b.hi) = (
            (b.lo - pivots::SLACK).max(all.lo),
            (b.hi + pivots::SLACK).min(all.hi),
        );
        sc.spec.start.theta_o = theta_o.clamp(b.lo, b.hi);
        Ok(sc)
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
            spec.object = file::by_name(o, "object", &lib.objects)?;
        }
        if let Some(t) = tool {
            spec.tool = file::by_name(t, "tool", &lib.tools)?;
        }
        if let Some(s) = surface {
            spec.friction = file::by_name(s, "surface", &lib.surfaces)?;
        }
        let parts: Vec<&str> = [object, tool, surface].into_iter().flatten().collect();
        if !parts.is_empty() {
            spec.name = format!("{} [{}]", spec.name, parts.join(", "));
        }
        Self::try_from(spec)
    }

    /// Checks every value against its physical range ([`limits`]); the
    /// error names the field and the value.
    fn validate(&self) -> Result<(), ScenarioError> {
        validate_object(&self.object)?;
        if self.name.chars().count() > limits::MAX_NAME {
            return Err(invalid(
                "name",
                limits::echo(&self.name),
                &format!("at most {} characters", limits::MAX_NAME),
            ));
        }
        if self.name.chars().any(char::is_control) {
            return Err(invalid(
                "name",
                limits::echo(&self.name),
                "no control characters (newlines, escapes)",
            ));
        }
        limits::GRAVITY.check("g", self.g)?;
        limits::LENGTH.check_all("tool.tip", &self.tool.tip)?;
        limits::LENGTH.check_all("tool.com", &self.tool.com)?;
        limits::TOOL_MASS.check("tool.mass", self.tool.mass)?;
        if self.tool.tip[0].hypot(self.tool.tip[1]) < limits::MIN_VERTEX_GAP {
            return Err(invalid(
                "tool.tip",
                format!("{:?}", self.tool.tip),
                "the contact point cannot be the grasp centre",
            ));
        }
        let f = self.friction;
        limits::FRICTION.check("friction.mu_a", f.mu_a)?;
        limits::FRICTION.check("friction.mu_b", f.mu_b)?;
        limits::FRICTION.check("friction.mu_c", f.mu_c)?;
        limits::ANGLE.check("object.phi_v", self.phi_v)?;
        limits::RHO.check("object.rho", self.rho)?;
        limits::DT.check("task.dt", self.dt)?;
        if self.horizon == 0 || self.horizon > MAX_HORIZON {
            return Err(invalid(
                "task.horizon",
                self.horizon,
                &format!("must be in 1..={MAX_HORIZON}"),
            ));
        }
        for (i, name) in ["theta_o", "theta_t", "theta_g"].iter().enumerate() {
            limits::RATE.check(&format!("task.rate.{name}"), self.rate[i])?;
            let r = self.bounds[i];
            let field = format!("bounds.{name}");
            limits::ANGLE.check(&format!("{field}.lo"), r.lo)?;
            limits::ANGLE.check(&format!("{field}.hi"), r.hi)?;
            if r.lo >= r.hi {
                return Err(invalid(
                    &field,
                    format!("[{}, {}]", angle(r.lo), angle(r.hi)),
                    "lower bound must be below upper",
                ));
            }
            let s = limits::ANGLE.check(&format!("task.start.{name}"), self.start.to_array()[i])?;
            if s < r.lo || s > r.hi {
                return Err(invalid(
                    &format!("task.start.{name}"),
                    angle(s),
                    &format!("outside {field} [{}, {}]", angle(r.lo), angle(r.hi)),
                ));
            }
            limits::WEIGHT.check(&format!("weights.q.{name}"), self.q[i])?;
        }
        for (name, &r) in ["x", "y"].iter().zip(&self.r) {
            limits::WEIGHT.check(&format!("weights.r.{name}"), r)?;
        }
        limits::ANGLE.check("task.goal", self.goal)?;
        let b = self.bounds[0];
        if self.goal < b.lo || self.goal > b.hi {
            return Err(invalid(
                "task.goal",
                angle(self.goal),
                &format!("outside bounds.theta_o [{}, {}]", angle(b.lo), angle(b.hi)),
            ));
        }
        limits::F_MAX.check("bounds.f_max", self.f_max)?;
        Ok(())
    }

    /// The same scenario with another horizon, checked.
    pub fn with_horizon(self, horizon: usize) -> Result<Self, ScenarioError> {
        Self::try_from(ScenarioSpec {
            horizon,
            ..self.spec
        })
    }

    /// The same scenario at another pace, `dt` seconds per knot, checked.
    pub fn with_dt(self, dt: f64) -> Result<Self, ScenarioError> {
        Self::try_from(ScenarioSpec { dt, ..self.spec })
    }

    /// The same scenario with another goal θ_{O,g} (degrees), checked.
    pub fn with_goal_deg(self, goal_deg: f64) -> Result<Self, ScenarioError> {
        self.with_goal(goal_deg.to_radians())
    }

    /// The same scenario starting with the tool and the gripper at angle
    /// `theta` (radians: θ_{T,s} = θ_{G,s}, no grasp offset), checked.
    pub fn with_start_tool(self, theta: f64) -> Result<Self, ScenarioError> {
        let o = self.spec.start.theta_o;
        Self::try_from(ScenarioSpec {
            start: State::new(o, theta, theta),
            ..self.spec
        })
    }

    /// The same scenario with another object mass m_O (kg), checked.
    pub fn with_object_mass(&self, kg: f64) -> Result<Self, ScenarioError> {
        let mut spec = self.spec.clone();
        spec.object.mass = kg;
        Self::try_from(spec)
    }

    /// The same scenario with another goal θ_{O,g} (radians), checked.
    pub fn with_goal(self, goal: f64) -> Result<Self, ScenarioError> {
        Self::try_from(ScenarioSpec { goal, ..self.spec })
    }
}
