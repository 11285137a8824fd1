//! The cells of the paper's Tables I and II, and harder ones it did not
//! try: what each disturbs, its key (`d1:10`), and the paper's numbers.
use crate::daemon::ControllerKind;

/// The table a cell belongs to, with its key in the JSON output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(into = "&'static str")]
pub enum Group {
    /// Table I, disturbance 1: the tool slipped in the grasp at t = 0.
    Disturbance1,
    /// Table I, disturbance 2: an unexpected contact on the object.
    Disturbance2,
    /// Table II: the planner and the MPC believe another object mass.
    Mass,
    /// Cells the paper did not try.
    Harder,
}

impl From<Group> for &'static str {
    fn from(g: Group) -> Self {
        g.json_key()
    }
}

impl Group {
    /// The prefix of the cells' keys in `--cells`.
    pub fn prefix(self) -> &'static str {
        match self {
            Self::Disturbance1 => "d1",
            Self::Disturbance2 => "d2",
            Self::Mass => "mass",
            Self::Harder => "x",
        }
    }

    pub fn json_key(self) -> &'static str {
        match self {
            Self::Disturbance1 => "disturbance1",
            Self::Disturbance2 => "disturbance2",
            Self::Mass => "mass",
            Self::Harder => "harder",
        }
    }
}

/// What a cell does to the plant or to the planner's belief.
#[derive(Debug, Clone, PartialEq)]
pub enum Kind {
    /// θ_S (degrees) at t = 0, after contact B was made (the paper's case).
    SlipAfterContact(f64),
    /// θ_S (degrees) at t = 0 before contact: the tool's tip starts off B.
    SlipBeforeContact(f64),
    /// Unexpected contacts starting at these knots.
    Contacts(Vec<usize>),
    /// The object mass (kg) the planner and the MPC believe (the plant has
    /// R1's 100 g).
    BelievedMass(f64),
    /// The plant's μ_A and μ_B as multiples of what the planner believes.
    Friction(f64),
    /// A library object or tool in place of R1's, with a 10° slip after
    /// contact.
    Part {
        object: Option<&'static str>,
        tool: Option<&'static str>,
    },
}

/// The paper's successes out of 5 in a cell.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PaperCell {
    /// `None`: "N/A" (not run in the paper).
    pub open: Option<u32>,
    pub closed: u32,
}

impl PaperCell {
    pub fn wins(self, c: ControllerKind) -> Option<u32> {
        match c {
            ControllerKind::Open => self.open,
            ControllerKind::Closed => Some(self.closed),
        }
    }
}

/// One cell: its table, key and disturbance, and the paper's numbers
/// (`None` for the cells it did not try).
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    pub group: Group,
    /// The key within its group (`"10"`, `"40"`, `"0.2"`, `"slip20"`).
    pub key: &'static str,
    pub kind: Kind,
    pub paper: Option<PaperCell>,
    /// What the column shows, for the printed table.
    pub label: &'static str,
}

impl Cell {
    /// `d1:10`, `mass:0.2`, `x:spatula`.
    pub fn id(&self) -> String {
        format!("{}:{}", self.group.prefix(), self.key)
    }
}

/// Every cell, in the order of the paper's tables, then the harder ones.
pub fn all() -> Vec<Cell> {
    use Group::*;
    use Kind::*;
    let cell = |group, key, kind, paper: Option<(Option<u32>, u32)>, label| Cell {
        group,
        key,
        kind,
        paper: paper.map(|(open, closed)| PaperCell { open, closed }),
        label,
    };
    vec![
        cell(
            Disturbance1,
            "5",
            SlipAfterContact(5.0),
            Some((Some(4), 5)),
            "θ_S 5°",
        ),
        cell(
            Disturbance1,
            "10",
            SlipAfterContact(10.0),
            Some((Some(0), 5)),
            "θ_S 10°",
        ),
        cell(
            Disturbance1,
            "15",
            SlipAfterContact(15.0),
            Some((Some(0), 5)),
            "θ_S 15°",
        ),
        cell(
            Disturbance2,
            "40",
            Contacts(vec![40]),
            Some((Some(0), 5)),
            "knot 40",
        ),
        cell(
            Disturbance2,
            "150",
            Contacts(vec![150]),
            Some((None, 5)),
            "knot 150",
        ),
        cell(
            Mass,
            "0.015",
            BelievedMass(0.015),
            Some((Some(4), 5)),
            "m_O 15 g",
        ),
        cell(
            Mass,
            "0.2",
            BelievedMass(0.2),
            Some((Some(3), 5)),
            "m_O 200 g",
        ),
        cell(
            Mass,
            "1.0",
            BelievedMass(1.0),
            Some((Some(0), 5)),
            "m_O 1000 g",
        ),
        cell(Harder, "slip20", SlipAfterContact(20.0), None, "θ_S 20°"),
        cell(
            Harder,
            "before10",
            SlipBeforeContact(10.0),
            None,
            "10° before contact",
        ),
        cell(
            Harder,
            "every30",
            Contacts((30..160).step_by(30).collect()),
            None,
            "contact every 30 knots",
        ),
        cell(Harder, "mu-30", Friction(0.7), None, "μ_A, μ_B −30 %"),
        cell(Harder, "mu+30", Friction(1.3), None, "μ_A, μ_B +30 %"),
        cell(
            Harder,
            "trapezoid",
            Part {
                object: Some("trapezoid"),
                tool: None,
            },
            None,
            "trapezoid, 10° slip",
        ),
        cell(
            Harder,
            "spatula",
            Part {
                object: None,
                tool: Some("spatula"),
            },
            None,
            "spatula, 10° slip",
        ),
    ]
}

/// The cells `list` names (`d1:10,d2:40,mass:0.2`; a bare group prefix
/// such as `d1` takes the whole group; `all` or empty: every cell).
pub fn select(list: &str) -> Result<Vec<Cell>, String> {
    let every = all();
    let list = list.trim();
    if list.is_empty() || list == "all" {
        return Ok(every);
    }
    let mut out: Vec<Cell> = Vec::new();
    for want in list.split(',').map(str::trim).filter(|w| !w.is_empty()) {
        let hits: Vec<&Cell> = every
            .iter()
            .filter(|c| c.id() == want || c.group.prefix() == want)
            .collect();
        if hits.is_empty() {
            let known: Vec<String> = every.iter().map(Cell::id).collect();
            return Err(format!(
                "--cells: unknown cell {:?} (known: {})",
                crate::model::limits::echo(want),
                known.join(", ")
            ));
        }
        for c in hits {
            if !out.contains(c) {
                out.push(c.clone());
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_are_picked_by_key_or_group_and_unknown_ones_are_named() {
        let ids = |l: &str| -> Vec<String> { select(l).unwrap().iter().map(Cell::id).collect() };
        assert_eq!(ids("d1:10,d2:40,mass:0.2"), ["d1:10", "d2:40", "mass:0.2"]);
        assert_eq!(ids("d2"), ["d2:40", "d2:150"]);
        assert_eq!(ids("d2:40,d2"), ["d2:40", "d2:150"]);
        assert_eq!(ids("").len(), 15);
        let e = select("d1:7").unwrap_err();
        assert!(e.contains("\"d1:7\"") && e.contains("d1:5"), "{e}");
    }

    #[test]
    fn the_paper_numbers_are_tables_one_and_two() {
        let paper: Vec<_> = all().iter().filter_map(|c| c.paper).collect();
        let open: Vec<_> = paper.iter().map(|p| p.open).collect();
        assert_eq!(
            open,
            [
                Some(4),
                Some(0),
                Some(0),
                Some(0),
                None,
                Some(4),
                Some(3),
                Some(0)
            ]
        );
        assert!(paper.iter().all(|p| p.closed == 5));
    }
}
