//! The robot's speed limits, and the command duration that keeps within
//! them: a command the robot would refuse as too fast is sent slower
//! instead (it is reached later, on the same line).

/// The fastest a command may move the gripper (m/s) and turn it (rad/s),
/// measured from where the last command was taking it; `f64::INFINITY`:
/// no limit stated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedLimits {
    pub speed: f64,
    pub turn: f64,
}

/// The share of a limit the daemon plans to use: room for the driver's
/// tick and for the clock between the reading and the command.
const USE: f64 = 0.9;

impl SpeedLimits {
    /// No limit stated.
    pub const NONE: Self = Self {
        speed: f64::INFINITY,
        turn: f64::INFINITY,
    };

    /// From the interface's fields, where 0 (or anything not positive and
    /// finite) means not stated.
    pub fn stated(speed: f64, turn: f64) -> Self {
        let or_none = |v: f64| {
            if v.is_finite() && v > 0.0 {
                v
            } else {
                f64::INFINITY
            }
        };
        Self {
            speed: or_none(speed),
            turn: or_none(turn),
        }
    }

    /// The least time (s) in which the gripper may go from `from` to `to`
    /// at the limits.
    fn least(&self, from: ([f64; 2], f64), to: ([f64; 2], f64)) -> f64 {
        let dist = (to.0[0] - from.0[0]).hypot(to.0[1] - from.0[1]);
        (dist / self.speed).max((to.1 - from.1).abs() / self.turn)
    }

    /// Whether going from `from` to `to` over `duration` (s) keeps within
    /// the limits (what a robot checks of a command).
    pub fn allows(&self, from: ([f64; 2], f64), to: ([f64; 2], f64), duration: f64) -> bool {
        self.least(from, to) <= duration
    }

    /// The least duration ≥ `duration` (s) in which the gripper may go to
    /// `to` from any pose in `from` within [`USE`] of the limits: the poses
    /// its command may be at when this one arrives (where it was read to
    /// be, and the targets sent since; it moves on straight lines between
    /// them, so the farthest is one of them).
    pub fn duration(&self, from: &[([f64; 2], f64)], to: ([f64; 2], f64), duration: f64) -> f64 {
        from.iter()
            .fold(duration, |d, &p| d.max(self.least(p, to) / USE))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_command_too_fast_is_slowed_to_the_limit_and_one_within_is_not() {
        let l = SpeedLimits::stated(1.0, std::f64::consts::TAU);
        let from = [([0.0, 0.0], 0.0)];
        // 3 cm and 0.1 rad in 0.1 s: 0.3 m/s and 1 rad/s, within both.
        assert_eq!(l.duration(&from, ([0.03, 0.0], 0.1), 0.1), 0.1);
        // 0.3 m in 0.1 s is 3 m/s: at 0.9 m/s it takes 1/3 s.
        let d = l.duration(&from, ([0.18, 0.24], 0.0), 0.1);
        assert!((d - 0.3 / 0.9).abs() < 1e-12, "{d}");
        // π rad in 0.1 s: at 0.9 · 2π rad/s it takes 1/1.8 s.
        let d = l.duration(&from, ([0.0, 0.0], std::f64::consts::PI), 0.1);
        assert!((d - 1.0 / 1.8).abs() < 1e-12, "{d}");
    }

    #[test]
    fn a_robot_allows_what_its_limits_allow() {
        let l = SpeedLimits::stated(1.0, std::f64::consts::TAU);
        let at = ([0.0, 0.0], 0.0);
        // 5 cm in 0.1 s is 0.5 m/s; 20 cm is 2 m/s; 1 rad in 0.1 s is 10 rad/s.
        assert!(l.allows(at, ([0.03, 0.04], 0.0), 0.1));
        assert!(!l.allows(at, ([0.2, 0.0], 0.0), 0.1));
        assert!(!l.allows(at, ([0.0, 0.0], 1.0), 0.1));
    }

    #[test]
    fn the_farthest_pose_the_command_may_be_at_sets_the_duration() {
        let l = SpeedLimits::stated(1.0, 0.0);
        // The command may still be at 0 or already at 0.2 m: 0.5 m is 0.5 m
        // from the first, so 0.5 / 0.9 s.
        let from = [([0.2, 0.0], 0.0), ([0.0, 0.0], 0.0)];
        let d = l.duration(&from, ([0.5, 0.0], 9.0), 0.0);
        assert!((d - 0.5 / 0.9).abs() < 1e-12, "{d}");
        // A turn limit of 0 is none stated: 9 rad did not count.
        assert_eq!(SpeedLimits::stated(0.0, -1.0), SpeedLimits::NONE);
        assert_eq!(
            SpeedLimits::NONE.duration(&from, ([9.0, 0.0], 9.0), 0.1),
            0.1
        );
    }
}
