//! The scenario file's TOML form (degrees, library names) and the embedded
//! library it names entries of.
use super::{
    exact, limits, Friction, ObjectSpec, Range, ScenarioError, ScenarioSpec, ToolSpec, LIBRARY_TOML,
};
use serde::Deserialize;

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
    #[serde(deserialize_with = "exact")]
    start_deg: [f64; 3],
    goal_deg: f64,
    horizon: usize,
    #[serde(deserialize_with = "exact")]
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
    #[serde(deserialize_with = "exact")]
    theta_o_deg: [f64; 2],
    #[serde(deserialize_with = "exact")]
    theta_t_deg: [f64; 2],
    #[serde(deserialize_with = "exact")]
    theta_g_deg: [f64; 2],
    f_max: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WeightsFile {
    #[serde(deserialize_with = "exact")]
    q: [f64; 3],
    #[serde(deserialize_with = "exact")]
    r: [f64; 2],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ScenarioFile {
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
    pub(super) fn into_spec(self, lib: &Library) -> Result<ScenarioSpec, ScenarioError> {
        let rad = f64::to_radians;
        let (task, bounds) = (self.task, self.bounds);
        Ok(ScenarioSpec {
            name: self.name,
            g: self.g,
            object: resolve(self.object, "object", &lib.objects)?,
            tool: resolve(self.tool, "tool", &lib.tools)?,
            friction: resolve(self.friction, "friction (surface)", &lib.surfaces)?,
            start: task.start_deg.map(rad).into(),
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

type Table = std::collections::BTreeMap<String, toml::Table>;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct LibraryFile {
    object: Table,
    tool: Table,
    surface: Table,
}

/// The embedded library of objects, tools and surfaces (friction sets), and
/// each entry's one-line description.
pub struct Library {
    pub objects: std::collections::BTreeMap<String, ObjectSpec>,
    pub tools: std::collections::BTreeMap<String, ToolSpec>,
    pub surfaces: std::collections::BTreeMap<String, Friction>,
    /// "object.box" → its description.
    pub descriptions: std::collections::BTreeMap<String, String>,
}

impl Library {
    pub fn embedded() -> Result<Self, ScenarioError> {
        let parse = |message: String| ScenarioError::Parse {
            origin: "library.toml".into(),
            message,
        };
        let f: LibraryFile = toml::from_str(LIBRARY_TOML).map_err(|e| parse(e.to_string()))?;
        let mut descriptions = std::collections::BTreeMap::new();
        // Each entry is its spec plus a `description` (kept out of the spec,
        // whose fields a scenario file and the gRPC API share).
        let mut entries = |kind: &str, table: Table| {
            table
                .into_iter()
                .map(|(name, mut t)| {
                    if let Some(toml::Value::String(d)) = t.remove("description") {
                        descriptions.insert(format!("{kind}.{name}"), d);
                    }
                    (name, t)
                })
                .collect::<Vec<_>>()
        };
        fn specs<T: serde::de::DeserializeOwned>(
            kind: &str,
            entries: Vec<(String, toml::Table)>,
        ) -> Result<std::collections::BTreeMap<String, T>, ScenarioError> {
            entries
                .into_iter()
                .map(|(name, t)| {
                    t.try_into()
                        .map(|v| (name.clone(), v))
                        .map_err(|e| ScenarioError::Parse {
                            origin: "library.toml".into(),
                            message: format!("{kind}.{name}: {e}"),
                        })
                })
                .collect()
        }
        let (o, t, s) = (
            entries("object", f.object),
            entries("tool", f.tool),
            entries("surface", f.surface),
        );
        Ok(Self {
            objects: specs("object", o)?,
            tools: specs("tool", t)?,
            surfaces: specs("surface", s)?,
            descriptions,
        })
    }

    /// An entry's description ("" when it has none).
    pub fn describe(&self, kind: &str, name: &str) -> &str {
        self.descriptions
            .get(&format!("{kind}.{name}"))
            .map_or("", String::as_str)
    }
}

/// An inline table as it is, a name as its library entry.
fn resolve<T: Clone>(
    n: Named<T>,
    kind: &'static str,
    lib: &std::collections::BTreeMap<String, T>,
) -> Result<T, ScenarioError> {
    match n {
        Named::Inline(t) => Ok(t),
        Named::Name(name) => by_name(&name, kind, lib),
    }
}

/// The library entry `name` of a `kind`; unknown, the error lists the known.
pub(super) fn by_name<T: Clone>(
    name: &str,
    kind: &'static str,
    lib: &std::collections::BTreeMap<String, T>,
) -> Result<T, ScenarioError> {
    lib.get(name)
        .cloned()
        .ok_or_else(|| ScenarioError::Unknown {
            kind,
            known: lib.keys().cloned().collect::<Vec<_>>().join(", "),
            name: limits::echo(name),
        })
}
