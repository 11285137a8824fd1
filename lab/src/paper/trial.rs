//! One seeded, randomized trial of a cell: the scenario the planner
//! believes, the plant's disturbances, and the episode on the plant
//! ([`Plant`]: rapier2d or MuJoCo) with the open or the closed loop.
use super::cells::{Cell, Kind};
use super::plant::Plant;
use crate::daemon::{
    run_episode, ControllerConfig, ControllerKind, EpisodeConfig, EpisodeResult, Planner,
};
use crate::model::{Scenario, ScenarioError};
use crate::robot::Disturbances;
use crate::sim::{Push, SlipAt, Start};
use crate::tactile::{Noise, SlipRegression};

/// Disturbance 2, the unexpected contact: a finger presses the object's
/// left face at mid-height (`CONTACT_POINT`, object frame) horizontally
/// towards the tool (+x, against the object's turn) for
/// `CONTACT_DURATION`, with [`Protocol::contact_force`] newtons
/// (`CONTACT_FORCE` by default: where the contact at knot 40 breaks the open
/// loop's contact B; below 2 N the open loop rides it out, at 5 N A slides
/// whatever the controller — measured, README).
pub const CONTACT_POINT: [f64; 2] = [0.0, 0.06];
pub const CONTACT_DURATION: f64 = 0.3;
pub const CONTACT_FORCE: f64 = 3.0;

/// Knots an episode runs past the plan's end (1 s on R1, as
/// [`EpisodeConfig`]'s hold): a contact at knot 150 drawn 10 % late falls
/// at knot 165, inside the episode at any knot time.
pub const HOLD_KNOTS: f64 = 10.0;

/// What the planner believes in Table II: R1 with the object's mass
/// changed, and limits wide enough that every believed mass can be planned
/// (with R1's F_max = 5 N, 1000 g is infeasible: E_y must carry 9.81 N;
/// with R1's μ_C = 0.8, 15 g is: the tool's weight at C needs more
/// friction). The plant is unchanged: its grasp is a spring, not a cone.
pub const MASS_F_MAX: f64 = 20.0;
pub const MASS_MU_C: f64 = 1.0;

/// Table II's planner: `r1` believing the object weighs `kg`, with
/// [`MASS_F_MAX`] and [`MASS_MU_C`].
pub fn believed_mass(r1: &Scenario, kg: f64) -> Result<Scenario, ScenarioError> {
    let mut spec = r1.spec().clone();
    spec.object.mass = kg;
    spec.f_max = MASS_F_MAX;
    spec.friction.mu_c = MASS_MU_C;
    Scenario::try_from(spec)
}

/// How a bench run is set up (the same for every cell).
#[derive(Debug, Clone)]
pub struct Protocol {
    /// The unexpected contact's force (N).
    pub contact_force: f64,
    /// Trial `i` is seeded with `seed + i`, in every cell (so trial i has the
    /// same randomization across cells and both controllers).
    pub seed: u64,
    /// The plant every trial runs on.
    pub plant: Plant,
    /// The θ_S regression every episode uses (fitted once, on the plant's
    /// pads).
    pub tactile: SlipRegression,
    /// The controller's settings (both loops' lead, the closed loop's MPC).
    pub control: ControllerConfig,
}

impl Protocol {
    /// On the rapier plant, with the θ_S regression an episode seeded
    /// `seed` would fit, and the default controller.
    pub fn new(contact_force: f64, seed: u64) -> anyhow::Result<Self> {
        Self::on(Plant::Rapier, contact_force, seed)
    }

    /// [`Protocol::new`] on `plant` (its pads' regression).
    pub fn on(plant: Plant, contact_force: f64, seed: u64) -> anyhow::Result<Self> {
        Ok(Self {
            contact_force,
            seed,
            plant,
            tactile: plant.regression(seed)?,
            control: ControllerConfig::default(),
        })
    }
}

/// [`Draw`]'s ranges, as the bench's JSON states them.
pub const RANDOMIZED: &str =
    "pad noise; disturbance size and timing ±10 %; μ_A, μ_B ±10 %; object shift ±1 mm, tilt 0–0.5°";

/// What trial `seed` randomizes, drawn once per trial (the ranges
/// [`RANDOMIZED`] states).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Draw {
    pub seed: u64,
    /// The disturbance's size and timing, as multiples of nominal (±10 %).
    pub size: f64,
    pub timing: f64,
    /// The plant's μ_A and μ_B, as multiples of the planner's (±10 %).
    pub friction: [f64; 2],
    /// The object's displacement along the table (±1 mm) and its tilt
    /// about A (0 to 0.5°: the table stops it from going below 0).
    pub shift_m: f64,
    pub tilt_rad: f64,
}

impl Draw {
    pub fn new(seed: u64) -> Self {
        let mut n = Noise::new(seed ^ 0x007A_81E5);
        let mut within = |lo: f64, hi: f64| lo + (hi - lo) * n.uniform();
        Self {
            seed,
            size: within(0.9, 1.1),
            timing: within(0.9, 1.1),
            friction: [within(0.9, 1.1), within(0.9, 1.1)],
            shift_m: within(-1e-3, 1e-3),
            tilt_rad: within(0.0, 0.5f64.to_radians()),
        }
    }
}

/// A trial's set-up: the scenario the planner believes, the plant's.
pub struct TrialSetup {
    pub planner: Scenario,
    pub plant: Scenario,
    pub disturbances: Disturbances,
}

/// The set-up of `cell` for draw `d`, on R1 (`r1`).
pub fn setup(cell: &Cell, d: &Draw, r1: &Scenario, p: &Protocol) -> anyhow::Result<TrialSetup> {
    let mut dist = Disturbances {
        start: Start {
            object_shift: d.shift_m,
            object_tilt: d.tilt_rad,
            ..Start::default()
        },
        friction_scale: d.friction,
        ..Disturbances::default()
    };
    let slip = |deg: f64, at| Start {
        slip: (deg * d.size).to_radians(),
        slip_at: at,
        ..dist.start
    };
    let (mut planner, mut plant) = (r1.clone(), r1.clone());
    match &cell.kind {
        Kind::SlipAfterContact(deg) => dist.start = slip(*deg, SlipAt::Contact),
        Kind::SlipBeforeContact(deg) => dist.start = slip(*deg, SlipAt::Before),
        Kind::Contacts(knots) => {
            dist.pushes = knots
                .iter()
                .map(|&k| Push {
                    at: k as f64 * r1.dt * d.timing,
                    duration: CONTACT_DURATION,
                    force: [p.contact_force * d.size, 0.0],
                    point: Some(CONTACT_POINT),
                })
                .collect();
        }
        Kind::BelievedMass(kg) => {
            planner = believed_mass(r1, *kg)?;
            // The plant keeps R1's object (its mass is passed as the plant's).
            plant = planner.clone();
            dist.plant_mass = Some(r1.object.mass);
        }
        Kind::Friction(scale) => {
            dist.friction_scale = [d.friction[0] * scale, d.friction[1] * scale];
        }
        Kind::Part { object, tool } => {
            planner = r1.clone().with_parts(*object, *tool, None)?;
            plant = planner.clone();
            dist.start = slip(10.0, SlipAt::Contact);
        }
    }
    Ok(TrialSetup {
        planner,
        plant,
        disturbances: dist,
    })
}

/// Runs one episode of `cell`'s trial `d` with `controller`.
pub fn run(
    cell: &Cell,
    d: &Draw,
    controller: ControllerKind,
    r1: &Scenario,
    p: &Protocol,
    planner: &mut (dyn Planner + Send),
) -> anyhow::Result<EpisodeResult> {
    let s = setup(cell, d, r1, p)?;
    let mut robot = p.plant.robot(&s.plant, &s.disturbances, d.seed)?;
    let cfg = EpisodeConfig {
        controller,
        seed: d.seed,
        tactile_model: Some(p.tactile.clone()),
        hold: HOLD_KNOTS * s.planner.dt,
        ..EpisodeConfig::with(p.control)
    };
    run_episode(&s.planner, &cfg, planner, robot.as_mut())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_stay_within_their_ranges_and_repeat_with_the_seed() {
        for seed in 1..200 {
            let d = Draw::new(seed);
            assert_eq!(d, Draw::new(seed));
            for m in [d.size, d.timing, d.friction[0], d.friction[1]] {
                assert!((0.9..=1.1).contains(&m), "{d:?}");
            }
            assert!(d.shift_m.abs() <= 1e-3 && (0.0..=0.5f64.to_radians()).contains(&d.tilt_rad));
        }
        assert_ne!(Draw::new(1), Draw::new(2));
    }
}
