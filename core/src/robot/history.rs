//! The encoders' pose at a tactile frame's time. The pads deliver frames at
//! their own rate (30 Hz in the simulator, GelSlim's camera rate), so at a
//! faster loop a reading's newest frame can predate its encoders by up to a
//! frame period. θ_S from that frame belongs with the pose the gripper had
//! then: paired with the current pose instead, a turn of the gripper within
//! the period shows as a jump of the estimated θ_O (`bench/RESULTS.md`,
//! "At 50 Hz").
use std::collections::VecDeque;

/// Readings kept: a frame is at most a few control periods old.
const KEPT: usize = 16;

/// The last readings' encoder poses (p_S, θ_G), by robot time.
#[derive(Debug, Clone, Default)]
pub struct EncoderHistory {
    poses: VecDeque<(f64, [f64; 2], f64)>,
}

impl EncoderHistory {
    /// Records a reading's pose; a time not after the last one's replaces
    /// the history (the robot's clock restarted).
    pub fn push(&mut self, t: f64, p_s: [f64; 2], theta_g: f64) {
        if self.poses.back().is_some_and(|&(last, ..)| t <= last) {
            self.poses.clear();
        }
        if self.poses.len() == KEPT {
            self.poses.pop_front();
        }
        self.poses.push_back((t, p_s, theta_g));
    }

    /// The pose at time `t`, linear between the readings around it; the
    /// newest pose after them, the oldest before them (`None` when empty).
    pub fn at(&self, t: f64) -> Option<([f64; 2], f64)> {
        let &(t1, p1, a1) = self.poses.back()?;
        if t >= t1 {
            return Some((p1, a1));
        }
        let after = self.poses.iter().position(|&(ti, ..)| ti > t)?;
        let (tb, pb, ab) = self.poses[after];
        let Some(&(ta, pa, aa)) = after.checked_sub(1).and_then(|i| self.poses.get(i)) else {
            return Some((pb, ab));
        };
        let s = (t - ta) / (tb - ta);
        let lerp = |a: f64, b: f64| a + s * (b - a);
        Some(([lerp(pa[0], pb[0]), lerp(pa[1], pb[1])], lerp(aa, ab)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn history() -> EncoderHistory {
        let mut h = EncoderHistory::default();
        // The gripper turns 2° = 0.0349 rad and moves 1 mm in x per 20 ms.
        for k in 0..4 {
            let t = 0.02 * k as f64;
            h.push(t, [0.1 + 1e-3 * k as f64, 0.2], 0.0349 * k as f64);
        }
        h
    }

    #[test]
    fn a_frame_between_readings_gets_the_pose_interpolated_to_its_time() {
        // 13.3 ms into the tick from 0.02 s to 0.04 s: two thirds of the way.
        let (p, a) = history().at(0.02 + 0.04 / 3.0).unwrap();
        assert!((p[0] - (0.101 + 2e-3 / 3.0)).abs() < 1e-12, "{p:?}");
        assert_eq!(p[1], 0.2);
        assert!((a - 0.0349 * (1.0 + 2.0 / 3.0)).abs() < 1e-12, "{a}");
    }

    #[test]
    fn a_frame_at_or_after_the_newest_reading_gets_the_newest_pose() {
        let h = history();
        let newest = Some(([0.1 + 1e-3 * 3.0, 0.2], 0.0349 * 3.0));
        assert_eq!(h.at(0.06), newest);
        assert_eq!(h.at(0.07), newest);
        assert_eq!(h.at(0.02), Some(([0.1 + 1e-3, 0.2], 0.0349)));
    }

    #[test]
    fn a_frame_older_than_the_history_gets_the_oldest_pose_and_a_restart_clears_it() {
        let mut h = history();
        assert_eq!(h.at(-1.0), Some(([0.1, 0.2], 0.0)));
        for k in 0..KEPT + 3 {
            h.push(1.0 + k as f64, [0.0, 0.0], k as f64);
        }
        assert_eq!(h.poses.len(), KEPT);
        assert_eq!(h.at(0.0), Some(([0.0, 0.0], 3.0)));
        h.push(0.5, [9.0, 9.0], 9.0);
        assert_eq!(h.poses.len(), 1);
        assert_eq!(h.at(0.0), Some(([9.0, 9.0], 9.0)));
        assert_eq!(EncoderHistory::default().at(0.0), None);
    }
}
