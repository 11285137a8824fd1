//! A cell's result read back from its JSON: a `bench paper --jobs` child
//! process answers with the JSON one process prints.
use super::{Cell, CellResult, Name, PerLoop, TrialFailure, ERROR, UNKNOWN};
use crate::daemon::{Cause, CauseKind};
use serde::{Deserialize, Deserializer};

/// A cell's tally as its JSON has it.
#[derive(Deserialize)]
struct Tally {
    open: usize,
    closed: usize,
    trials: usize,
    failures: Vec<TrialFailure>,
    final_theta_o_deg: PerLoop,
    #[serde(default)]
    mass_estimate_kg: PerLoop,
}

impl CellResult {
    /// `cell`'s result from its JSON.
    pub fn from_json(cell: Cell, v: serde_json::Value) -> Result<Self, serde_json::Error> {
        let t: Tally = serde_json::from_value(v)?;
        Ok(Self {
            paper: cell.paper,
            cell,
            open: t.open,
            closed: t.closed,
            trials: t.trials,
            failures: t.failures,
            final_theta_o_deg: t.final_theta_o_deg,
            mass_estimate_kg: t.mass_estimate_kg,
        })
    }
}

/// `s` as the one of `names` it is.
fn pick<E: serde::de::Error>(s: &str, mut names: impl Iterator<Item = Name>) -> Result<Name, E> {
    names
        .find(|n| *n == s)
        .ok_or_else(|| E::custom(format!("unknown name {s:?}")))
}

/// A failure's `kind`.
pub(super) fn kind<'de, D: Deserializer<'de>>(d: D) -> Result<Name, D::Error> {
    let names = CauseKind::ALL.map(CauseKind::name).into_iter();
    pick(&String::deserialize(d)?, names.chain([ERROR, UNKNOWN]))
}

/// A failure's `contact`: one a [`Cause`] names ("A", "B"), or null.
pub(super) fn contact<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Name>, D::Error> {
    let names = || {
        CauseKind::ALL
            .into_iter()
            .filter_map(|k| Cause::new(k, None).contact)
    };
    Option::<String>::deserialize(d)?
        .map(|s| pick(&s, names()))
        .transpose()
}

/// JSON writes NaN (an episode that could not run) as null.
pub(super) fn nan_for_null<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Option::<f64>::deserialize(d).map(|x| x.unwrap_or(f64::NAN))
}

pub(super) fn nans_for_nulls<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    Vec::<Option<f64>>::deserialize(d)
        .map(|v| v.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
}

#[cfg(test)]
mod tests {
    use super::super::cells;
    use super::*;
    use crate::daemon::ControllerKind;

    fn d1_10() -> Cell {
        cells::select("d1:10")
            .ok()
            .and_then(|c| c.into_iter().next())
            .unwrap()
    }

    #[test]
    fn a_cell_reads_back_from_its_json_nulls_as_nans() {
        // As a child writes it: an episode that could not run has no angle.
        let v = serde_json::json!({
            "open": 0, "closed": 1, "trials": 2,
            "failures": [
                {"controller": "open", "trial": 1, "seed": 1, "contact": "B",
                 "kind": "b_lost", "t": 4.2, "final_theta_o_deg": 0.5, "why": "B lost"},
                {"controller": "closed", "trial": 2, "seed": 2, "contact": null,
                 "kind": "error", "t": null, "final_theta_o_deg": null, "why": "no plan"}
            ],
            "paper": {"open": 0, "closed": 5},
            "final_theta_o_deg": {"open": [0.5, 1.0], "closed": [20.1, null]}
        });
        let r = CellResult::from_json(d1_10(), v).unwrap();
        assert_eq!(
            (r.open, r.closed, r.trials, r.cell.id()),
            (0, 1, 2, "d1:10".into())
        );
        let (b, e) = (&r.failures[0], &r.failures[1]);
        assert_eq!(
            (b.controller, b.contact, b.kind, b.t),
            (ControllerKind::Open, Some("B"), "b_lost", Some(4.2))
        );
        assert_eq!(
            (e.controller, e.contact, e.kind, e.t),
            (ControllerKind::Closed, None, "error", None)
        );
        assert!(e.final_theta_o_deg.is_nan() && r.final_theta_o_deg.closed[1].is_nan());
        assert_eq!(r.final_theta_o_deg.open, [0.5, 1.0]);
    }

    #[test]
    fn a_cell_with_an_unknown_failure_kind_or_contact_is_refused() {
        let cell = |contact: &str, kind: &str| {
            serde_json::json!({
                "open": 0, "closed": 0, "trials": 1,
                "failures": [{"controller": "open", "trial": 1, "seed": 1, "contact": contact,
                    "kind": kind, "t": 1.0, "final_theta_o_deg": 0.0, "why": ""}],
                "final_theta_o_deg": {"open": [0.0], "closed": [0.0]}
            })
        };
        assert!(CellResult::from_json(d1_10(), cell("A", "a_slid")).is_ok());
        let e = CellResult::from_json(d1_10(), cell("A", "sideways")).unwrap_err();
        assert!(e.to_string().contains("\"sideways\""), "{e}");
        assert!(CellResult::from_json(d1_10(), cell("C", "b_lost")).is_err());
    }
}
