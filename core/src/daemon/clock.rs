//! The robot's clock against the daemon's monotonic one. A real-time robot's
//! clock must advance as the wall clock does; when it jumps (backwards, or
//! far ahead) or stalls, a reading's time no longer says when its state was,
//! so the loop stops rather than command from it.
use std::time::Instant;

/// How far the robot's clock may stray from the daemon's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClockLimits {
    /// The most the robot's clock may differ from the monotonic clock over
    /// one control step (s): a network round trip or a scheduling hiccup is
    /// well under it, a reset or a skipped second is not.
    pub max_jump: f64,
    /// The longest the robot's clock may stand still while the monotonic
    /// clock runs (s).
    pub max_stall: f64,
}

impl Default for ClockLimits {
    fn default() -> Self {
        Self {
            max_jump: 0.25,
            max_stall: 0.5,
        }
    }
}

/// Why the robot's clock cannot be trusted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ClockFault {
    #[error("the robot's clock went back {back:.3} s (from {from:.3} s to {to:.3} s)")]
    Backwards { from: f64, to: f64, back: f64 },
    #[error(
        "the robot's clock jumped: it advanced {robot:.3} s while {wall:.3} s passed (limit ±{limit:.3} s)"
    )]
    Jump { robot: f64, wall: f64, limit: f64 },
    #[error("the robot's clock stalled at {at:.3} s for {wall:.3} s (limit {limit:.3} s)")]
    Stall { at: f64, wall: f64, limit: f64 },
}

/// Checks each reading's time against the monotonic clock.
#[derive(Debug, Clone)]
pub struct ClockWatch {
    limits: ClockLimits,
    /// Whether the robot's clock runs on its own (a lockstep robot's clock
    /// moves only when told, so only its direction is checked).
    real_time: bool,
    last: Option<(f64, Instant)>,
    /// The robot's time and the instant it was first read unchanged.
    still_since: Option<(f64, Instant)>,
}

impl ClockWatch {
    pub fn new(limits: ClockLimits, real_time: bool) -> Self {
        Self {
            limits,
            real_time,
            last: None,
            still_since: None,
        }
    }

    /// The reading of robot time `t`, made at `now`.
    pub fn check(&mut self, t: f64, now: Instant) -> Result<(), ClockFault> {
        let Some((t0, w0)) = self.last.replace((t, now)) else {
            return Ok(());
        };
        if t < t0 {
            return Err(ClockFault::Backwards {
                from: t0,
                to: t,
                back: t0 - t,
            });
        }
        if !self.real_time {
            return Ok(());
        }
        let wall = secs(now, w0);
        let robot = t - t0;
        if t == t0 {
            let (at, since) = *self.still_since.get_or_insert((t0, w0));
            let still = secs(now, since);
            if still > self.limits.max_stall {
                return Err(ClockFault::Stall {
                    at,
                    wall: still,
                    limit: self.limits.max_stall,
                });
            }
            return Ok(());
        }
        self.still_since = None;
        if (robot - wall).abs() > self.limits.max_jump {
            return Err(ClockFault::Jump {
                robot,
                wall,
                limit: self.limits.max_jump,
            });
        }
        Ok(())
    }
}

fn secs(now: Instant, then: Instant) -> f64 {
    now.saturating_duration_since(then).as_secs_f64()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn after(start: Instant, s: f64) -> Instant {
        start + Duration::from_secs_f64(s)
    }

    fn watch(real_time: bool) -> (ClockWatch, Instant) {
        (
            ClockWatch::new(ClockLimits::default(), real_time),
            Instant::now(),
        )
    }

    #[test]
    fn a_clock_that_keeps_pace_passes() {
        let (mut w, t0) = watch(true);
        for i in 0..50 {
            // 0.1 s steps with ±20 ms of jitter between the two clocks.
            let jitter = if i % 2 == 0 { 0.02 } else { -0.02 };
            assert_eq!(
                w.check(0.1 * i as f64 + jitter, after(t0, 0.1 * i as f64)),
                Ok(())
            );
        }
    }

    #[test]
    fn backwards_is_a_fault_even_in_lockstep() {
        for real_time in [true, false] {
            let (mut w, t0) = watch(real_time);
            w.check(1.0, t0).unwrap();
            let e = w.check(0.5, after(t0, 0.1)).unwrap_err();
            assert!(matches!(e, ClockFault::Backwards { .. }), "{e}");
        }
    }

    #[test]
    fn a_jump_ahead_is_a_fault() {
        let (mut w, t0) = watch(true);
        w.check(1.0, t0).unwrap();
        w.check(1.1, after(t0, 0.1)).unwrap();
        // One step of 0.1 s on the monotonic clock, 2 s on the robot's.
        let e = w.check(3.1, after(t0, 0.2)).unwrap_err();
        assert_eq!(
            e,
            ClockFault::Jump {
                robot: 3.1 - 1.1,
                wall: 0.1,
                limit: 0.25
            }
        );
    }

    #[test]
    fn a_stall_is_a_fault_once_it_lasts() {
        let (mut w, t0) = watch(true);
        w.check(2.0, t0).unwrap();
        // Unchanged for 0.4 s: within the 0.5 s limit.
        for i in 1..=4 {
            w.check(2.0, after(t0, 0.1 * i as f64)).unwrap();
        }
        let e = w.check(2.0, after(t0, 0.6)).unwrap_err();
        assert!(
            matches!(e, ClockFault::Stall { at, .. } if at == 2.0),
            "{e}"
        );
    }

    #[test]
    fn a_lockstep_clock_may_stand_still_or_leap() {
        let (mut w, t0) = watch(false);
        w.check(0.0, t0).unwrap();
        w.check(0.0, after(t0, 5.0)).unwrap();
        w.check(10.0, after(t0, 5.1)).unwrap();
    }
}
