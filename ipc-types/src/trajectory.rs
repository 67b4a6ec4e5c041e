//! How long a straight tool move takes: the trapezoidal velocity profile.
//!
//! The twin (to decide `waypoint_timeout` and to drive its kinematic gripper), the simulated controller and the
//! timing model all use this one profile, so that a move's shape in time is defined once. A move accelerates at
//! `acceleration` up to `speed`, cruises, and brakes symmetrically; a move too short to reach `speed` is a
//! triangle.

/// The time profile of one straight move of `length` metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trapezoid {
    length: f64,
    /// The peak speed actually reached (below the limit on short moves).
    peak: f64,
    acceleration: f64,
    accel_time: f64,
    cruise_time: f64,
}

impl Trapezoid {
    /// The profile of a move of `length` with the given limits (both must be positive).
    pub fn new(length: f64, speed: f64, acceleration: f64) -> Trapezoid {
        let length = length.max(0.0);
        // Distance needed to reach `speed` and brake again.
        let ramp = speed * speed / acceleration;
        let (peak, accel_time, cruise_time) = if length >= ramp {
            (speed, speed / acceleration, (length - ramp) / speed)
        } else {
            let peak = (length * acceleration).sqrt();
            (peak, peak / acceleration, 0.0)
        };
        Trapezoid { length, peak, acceleration, accel_time, cruise_time }
    }

    pub fn duration(&self) -> f64 {
        2.0 * self.accel_time + self.cruise_time
    }

    pub fn length(&self) -> f64 {
        self.length
    }

    /// The fraction of the move covered after `t` seconds, in `[0, 1]`.
    pub fn fraction_at(&self, t: f64) -> f64 {
        if self.length <= 0.0 {
            return 1.0;
        }
        let t = t.clamp(0.0, self.duration());
        let a = self.acceleration;
        let distance = if t <= self.accel_time {
            0.5 * a * t * t
        } else if t <= self.accel_time + self.cruise_time {
            0.5 * a * self.accel_time * self.accel_time + self.peak * (t - self.accel_time)
        } else {
            let remaining = self.duration() - t;
            self.length - 0.5 * a * remaining * remaining
        };
        (distance / self.length).clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_move_cruises() {
        // 1 m at 0.5 m/s with 1 m/s²: 0.5 s up, 0.5 s down (0.25 m each), 1.5 s cruise.
        let p = Trapezoid::new(1.0, 0.5, 1.0);
        assert!((p.duration() - 2.5).abs() < 1e-12);
        assert!((p.fraction_at(0.5) - 0.125).abs() < 1e-12);
        assert!((p.fraction_at(1.25) - 0.5).abs() < 1e-12);
        assert_eq!(p.fraction_at(10.0), 1.0);
    }

    #[test]
    fn a_short_move_is_a_triangle() {
        // 0.01 m with 1 m/s² never reaches 0.5 m/s: peak 0.1 m/s after 0.1 s.
        let p = Trapezoid::new(0.01, 0.5, 1.0);
        assert!((p.duration() - 0.2).abs() < 1e-12);
        assert!((p.fraction_at(0.1) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn a_zero_length_move_takes_no_time() {
        let p = Trapezoid::new(0.0, 0.5, 1.0);
        assert_eq!(p.duration(), 0.0);
        assert_eq!(p.fraction_at(0.0), 1.0);
    }
}
