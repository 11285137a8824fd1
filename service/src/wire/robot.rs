//! Conversions between the robot types and `tactool.robot.v1` messages.
use super::rpb;
use crate::robot::{GripperCommand, RobotError};
use crate::sim::{Grip, Truth};
use crate::tactile::TactileFrame;

pub fn vec2(v: [f64; 2]) -> rpb::Vec2 {
    rpb::Vec2 { x: v[0], y: v[1] }
}

pub fn arr(v: &Option<rpb::Vec2>) -> [f64; 2] {
    v.as_ref().map_or([0.0; 2], |v| [v.x, v.y])
}

pub fn truth_msg(t: &Truth) -> rpb::Truth {
    rpb::Truth {
        t: t.t,
        theta_o: t.theta_o,
        theta_t: t.theta_t,
        theta_g: t.theta_g,
        theta_s: t.theta_s,
        p_g: Some(vec2(t.p_g)),
        p_s: Some(vec2(t.p_s)),
        contact_b: t.contact_b,
        slide_a: t.slide_a,
        slide_b: t.slide_b,
        lift_a: t.lift_a,
    }
}

pub fn truth(t: &rpb::Truth) -> Truth {
    Truth {
        t: t.t,
        theta_o: t.theta_o,
        theta_t: t.theta_t,
        theta_g: t.theta_g,
        theta_s: t.theta_s,
        p_g: arr(&t.p_g),
        p_s: arr(&t.p_s),
        contact_b: t.contact_b,
        slide_a: t.slide_a,
        slide_b: t.slide_b,
        lift_a: t.lift_a,
    }
}

pub fn frame_msg(t: f64, f: &TactileFrame) -> rpb::TactileFrame {
    rpb::TactileFrame {
        t,
        displacement: f.displacement.iter().map(|d| vec2(*d)).collect(),
    }
}

/// A frame from its message and the pads' marker layout (both pads).
pub fn frame(m: &rpb::TactileFrame, rest: &[[f64; 2]]) -> Result<TactileFrame, RobotError> {
    if m.displacement.len() != 2 * rest.len() {
        return Err(RobotError::Protocol(format!(
            "tactile frame with {} displacements, expected {} (2 pads × {} markers)",
            m.displacement.len(),
            2 * rest.len(),
            rest.len()
        )));
    }
    Ok(TactileFrame {
        rest: rest.to_vec(),
        displacement: m.displacement.iter().map(|d| [d.x, d.y]).collect(),
    })
}

pub fn grip_msg(g: Grip) -> rpb::Grip {
    match g {
        Grip::Firm => rpb::Grip::Firm,
        Grip::Pivot => rpb::Grip::Pivot,
    }
}

pub fn command_msg(c: &GripperCommand) -> rpb::GripperCommand {
    rpb::GripperCommand {
        p_g: Some(vec2(c.p_g)),
        theta_g: c.theta_g,
        grip: grip_msg(c.grip) as i32,
        duration: c.duration,
    }
}

pub fn command(m: &rpb::GripperCommand) -> Result<GripperCommand, RobotError> {
    let grip = match rpb::Grip::try_from(m.grip) {
        Ok(rpb::Grip::Firm) => Grip::Firm,
        Ok(rpb::Grip::Pivot) => Grip::Pivot,
        _ => {
            return Err(RobotError::Protocol(format!(
                "grip = {}: must be FIRM or PIVOT",
                m.grip
            )))
        }
    };
    let p_g = m
        .p_g
        .as_ref()
        .map(|v| [v.x, v.y])
        .ok_or_else(|| RobotError::Protocol("p_g is required".into()))?;
    Ok(GripperCommand {
        p_g,
        theta_g: m.theta_g,
        grip,
        duration: m.duration,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_truth_sample_crosses_the_wire_unchanged() {
        // Every field distinct, so that one dropped or swapped shows.
        let t = Truth {
            t: 1.5,
            theta_o: 0.1,
            theta_t: 2.2,
            theta_g: 2.3,
            theta_s: -0.1,
            p_g: [0.11, 0.22],
            p_s: [0.12, 0.21],
            contact_b: true,
            slide_a: 0.006,
            slide_b: 0.002,
            lift_a: 0.005,
        };
        assert_eq!(truth(&truth_msg(&t)), t);
    }
}
