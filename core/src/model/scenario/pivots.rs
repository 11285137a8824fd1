//! The pivot sequence (the paper's Remark 2): an object whose outline
//! overhangs its pivot A does not turn about A all the way. As θ_O grows
//! (or falls), another vertex meets the table and takes over as the pivot,
//! and so on. MODEL.md's single pivot is the one-segment case.
//!
//! With the polygon as it rests (θ_O = 0) and d = v - v_P a vertex seen from
//! the pivot P, v's height above the table at θ_O is |d| sin(θ_O + φ),
//! φ = atan2(d_y, d_x). Turning counter-clockwise, v meets the table where
//! θ_O + φ = π; clockwise, where θ_O + φ = 0 (2π). The first vertex to meet
//! it is the next pivot (of several collinear ones, the farthest: the
//! landed edge's far end), and it stays where it landed:
//! p_P' = p_P + R(θ_h) (v_P' - v_P). On that segment the object's frame has
//! its origin at P' and the same angle θ_O.
use super::ObjectSpec;
use crate::model::geometry::{add, rot_c, sub};
use std::f64::consts::{PI, TAU};

/// Below this a vertex counts as on the table (rad of θ_O + φ).
const ON_TABLE: f64 = 1e-9;

/// One segment: the object turns about polygon vertex `vertex`, which rests
/// at `p_a` in W, from θ_O = `from` to `to` (radians).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Pivot {
    pub vertex: usize,
    pub p_a: [f64; 2],
    pub from: f64,
    pub to: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PivotError {
    #[error("object.polygon[{vertex}] is below the table at θ_O = {deg:.2}° (the table is the line through the pivot A)")]
    BelowTable { vertex: usize, deg: f64 },
    #[error("object.polygon[{vertex}] is on the table on the side the object turns towards at θ_O = {deg:.2}°: it cannot pivot about vertex {pivot} that way")]
    Blocked {
        vertex: usize,
        pivot: usize,
        deg: f64,
    },
}

/// The segments from θ_O = `start` to `goal`, beginning with the object's
/// pivot resting at its `p_a`.
pub fn sequence(o: &ObjectSpec, start: f64, goal: f64) -> Result<Vec<Pivot>, PivotError> {
    let poly = &o.polygon;
    let turn = if goal >= start { 1.0 } else { -1.0 };
    let (mut vertex, mut p_a, mut from) = (o.pivot, o.p_a, start);
    let mut out = Vec::new();
    // Each hand-over turns the object further; a polygon has at most as
    // many as it has vertices per turn, and the angles are bounded.
    for _ in 0..4 * poly.len() {
        let mut next: Option<(f64, f64, usize)> = None; // (angle to go, |d|, vertex)
        for (i, v) in poly.iter().enumerate() {
            if i == vertex {
                continue;
            }
            let d = sub(*v, poly[vertex]);
            // θ_O + φ in [0, 2π): in [0, π] the vertex is above the table.
            let psi = (from + d[1].atan2(d[0])).rem_euclid(TAU);
            if psi > PI + ON_TABLE && psi < TAU - ON_TABLE {
                return Err(PivotError::BelowTable {
                    vertex: i,
                    deg: from.to_degrees(),
                });
            }
            // (Just under 2π is on the table too: at 0.)
            let psi = if psi >= TAU - ON_TABLE {
                0.0
            } else {
                psi.min(PI)
            };
            // How far the object turns before v meets the table.
            let go = if turn > 0.0 { PI - psi } else { psi };
            if go < ON_TABLE {
                return Err(PivotError::Blocked {
                    vertex: i,
                    pivot: vertex,
                    deg: from.to_degrees(),
                });
            }
            let len = d[0].hypot(d[1]);
            let better = match next {
                None => true,
                Some((g, l, _)) => go < g - ON_TABLE || (go < g + ON_TABLE && len > l),
            };
            if better {
                next = Some((go, len, i));
            }
        }
        let Some((go, _, landing)) = next else { break };
        let hand_over = from + turn * go;
        if turn * (hand_over - goal) >= 0.0 {
            break;
        }
        out.push(Pivot {
            vertex,
            p_a,
            from,
            to: hand_over,
        });
        p_a = add(p_a, rot_c(hand_over, sub(poly[landing], poly[vertex])));
        (vertex, from) = (landing, hand_over);
    }
    out.push(Pivot {
        vertex,
        p_a,
        from,
        to: goal,
    });
    Ok(out)
}

/// The segment θ_O is on: the last one whose range holds it (a hand-over
/// angle belongs to the segment it starts); outside, the nearest end's.
pub fn segment_at(seq: &[Pivot], theta_o: f64) -> usize {
    let turn = direction(seq);
    seq.iter()
        .rposition(|p| turn * (theta_o - p.from) >= 0.0)
        .unwrap_or(0)
}

/// How close to a hand-over a controller takes it as reached (rad, 1.5°):
/// near it the estimate comes short of the plant (on the peg, by 0.7–1°
/// with the old pivot's circle while the plant rested on the new one).
pub const REACHED: f64 = 1.5 * std::f64::consts::PI / 180.0;

/// How far a controller's segment reaches past its ends (rad, 2°: more
/// than [`REACHED`], so that the segment just switched to holds θ_O).
pub const SLACK: f64 = 2.0 * std::f64::consts::PI / 180.0;

/// The segment a controller at θ_O works on: [`segment_at`] [`REACHED`]
/// ahead of θ_O.
pub fn segment_reached(seq: &[Pivot], theta_o: f64) -> usize {
    segment_at(seq, theta_o + direction(seq) * REACHED)
}

/// The segment a controller on segment `current` goes on to at θ_O: on at
/// [`segment_reached`], back only once θ_O is [`SLACK`] behind the current
/// segment's start. The estimate fitted with a new pivot's circle starts
/// off short of the plant; switching back on it flip-flopped the models
/// (measured on the peg: the MPC then failed at every step).
pub fn segment_tracked(seq: &[Pivot], current: usize, theta_o: f64) -> usize {
    let ahead = segment_reached(seq, theta_o);
    match seq.get(current) {
        Some(p) if ahead < current && direction(seq) * (p.from - theta_o) <= SLACK => current,
        _ => ahead,
    }
}

/// +1 when the sequence turns the object counter-clockwise, −1 clockwise.
fn direction(seq: &[Pivot]) -> f64 {
    match seq.first() {
        Some(p) if p.to < p.from => -1.0,
        _ => 1.0,
    }
}

/// The object as it turns about `p`: its pivot index and position, so that
/// the scenario's derived frame (origin A, ^O r_B, ^O r_O) is that segment's.
pub fn object_on(o: &ObjectSpec, p: &Pivot) -> ObjectSpec {
    ObjectSpec {
        pivot: p.vertex,
        p_a: p.p_a,
        ..o.clone()
    }
}
