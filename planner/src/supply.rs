//! When each part is in its kit, and what that does to a plan's time: a skill starts at the later of the robot's
//! being free and its part's arrival, so a plan's time is its completion time, the waits included.
//!
//! The objective keeps the one property every exact planner here relies on: finishing a prefix earlier never makes
//! the rest finish later (`start = max(free, arrival)` does not decrease as `free` does not), so among plans that
//! reach the same (state, last skill) the one that got there first is never worse. The dynamic programs that keep
//! the earliest completion per node, and the search with `g` = completion time, stay exact.
//!
//! A supply without any arrival after the start is [`Supply::none`], and every computation here then adds the
//! skills' times in the order it always did, to the last bit: without supply lines every figure is unchanged.

use ipc_types::PartId;

/// Arrival times by part id, seconds after the start of an assembly (or of a plan, once [`Supply::since`] moved
/// the origin).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Supply {
    /// Empty when no part arrives after the origin: then nothing ever waits.
    arrivals: Vec<f64>,
}

impl Supply {
    /// Every part there from the start.
    pub fn none() -> Supply {
        Supply::default()
    }

    /// The supply of `arrivals` (by part id, seconds after the start); none where no arrival is after it.
    pub fn new(arrivals: Vec<f64>) -> Supply {
        if arrivals.iter().any(|&a| a > 0.0) { Supply { arrivals } } else { Supply::none() }
    }

    /// The cell file's `available_at` of every part.
    pub fn of(cell: &ipc_types::Cell) -> Supply {
        Supply::new(cell.parts.iter().map(|p| p.available_at).collect())
    }

    /// Whether some part arrives after the origin (else no plan ever waits).
    pub fn waits(&self) -> bool {
        !self.arrivals.is_empty()
    }

    /// When `part` is in its kit (0: from the start).
    pub fn arrival(&self, part: PartId) -> f64 {
        self.arrivals.get(part.index()).copied().unwrap_or(0.0)
    }

    /// The arrivals by part id for `parts` parts (zeros without supply).
    pub fn arrivals(&self, parts: usize) -> Vec<f64> {
        (0..parts).map(|i| self.arrivals.get(i).copied().unwrap_or(0.0)).collect()
    }

    /// How long a robot free at `free` waits for `part`.
    pub fn wait(&self, free: f64, part: PartId) -> f64 {
        if self.waits() { (self.arrival(part) - free).max(0.0) } else { 0.0 }
    }

    /// When a skill of `duration` on `part` ends, the robot free at `free`.
    pub fn after(&self, free: f64, part: PartId, duration: f64) -> f64 {
        if self.waits() { free.max(self.arrival(part)) + duration } else { free + duration }
    }

    /// The completion time of skills done one after the other from the origin, each with its duration.
    pub fn completion(&self, steps: impl IntoIterator<Item = (PartId, f64)>) -> f64 {
        steps.into_iter().fold(0.0, |t, (k, d)| self.after(t, k, d))
    }

    /// The time waited in total by skills done one after the other from the origin.
    pub fn waited(&self, steps: impl IntoIterator<Item = (PartId, f64)>) -> f64 {
        let (mut t, mut waited) = (0.0, 0.0);
        for (k, d) in steps {
            waited += self.wait(t, k);
            t = self.after(t, k, d);
        }
        waited
    }

    /// The same supply with `part` in its kit at `arrival` (seconds after the origin), every other part as before.
    #[must_use]
    pub fn with_arrival(&self, part: PartId, arrival: f64, parts: usize) -> Supply {
        let mut arrivals = self.arrivals(parts.max(part.index() + 1));
        arrivals[part.index()] = arrival;
        Supply::new(arrivals)
    }

    /// The same supply seen from `elapsed` seconds into the assembly: what a plan from the product's current state
    /// waits for.
    #[must_use]
    pub fn since(&self, elapsed: f64) -> Supply {
        if !self.waits() || elapsed == 0.0 {
            return self.clone();
        }
        Supply::new(self.arrivals.iter().map(|a| a - elapsed).collect())
    }
}

/// An operator's word on one part during an assembly: it is expected `eta_s` seconds from the moment the learning
/// takes the change (between two skills), 0 when it arrived. It holds for the assembly in progress, or for the next
/// one when taken between two; the cell's `available_at` holds again after it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupplyChange {
    pub part: PartId,
    /// Seconds from the moment the change is taken; 0: the part is there.
    pub eta_s: f64,
}

impl SupplyChange {
    /// Whether the operator said the part is there.
    pub fn arrived(&self) -> bool {
        self.eta_s == 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_skill_starts_when_both_the_robot_and_its_part_are_there() {
        let s = Supply::new(vec![0.0, 10.0]);
        assert!(s.waits());
        assert_eq!(s.after(3.0, PartId(1), 2.0), 12.0, "the robot waits 7 s for part 1");
        assert_eq!(s.after(11.0, PartId(1), 2.0), 13.0, "the part is there: no wait");
        assert_eq!(s.completion([(PartId(1), 2.0), (PartId(0), 5.0)]), 17.0);
        assert_eq!(s.completion([(PartId(0), 5.0), (PartId(1), 2.0)]), 12.0, "filling the wait saves 5 s");
        assert_eq!(s.waited([(PartId(0), 5.0), (PartId(1), 2.0)]), 5.0);
        assert_eq!(s.since(4.0).arrival(PartId(1)), 6.0);
        assert!(!s.since(10.0).waits(), "from the arrival on nothing waits");
        let later = s.with_arrival(PartId(0), 20.0, 2);
        assert_eq!((later.arrival(PartId(0)), later.arrival(PartId(1))), (20.0, 10.0));
        assert!(!s.with_arrival(PartId(1), 0.0, 2).waits(), "the late part arrived: nothing waits");
    }

    #[test]
    fn without_any_late_part_times_are_sums() {
        assert!(!Supply::new(vec![0.0, 0.0]).waits());
        let durations = [0.1, 0.2, 0.3];
        let steps = durations.iter().enumerate().map(|(i, &d)| (PartId(i as u8), d));
        let summed: f64 = durations.iter().sum();
        assert_eq!(Supply::none().completion(steps.clone()).to_bits(), summed.to_bits());
        assert_eq!(Supply::none().waited(steps), 0.0);
    }
}
