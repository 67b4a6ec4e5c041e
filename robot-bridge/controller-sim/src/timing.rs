//! The simulated robot's timing, as docs/controller.md defines it.
//!
//! The *nominal* duration of skill `k` after skill `j` is what the twin can compute from the cell alone: the
//! straight transit (the cell's transit speed and acceleration) from `j`'s last waypoint (home for the first
//! skill) to `k`'s first, plus each demonstrated segment of `k` under the trapezoidal profile of
//! [`ipc_types::trajectory::Trapezoid`] (the waypoint's speed and acceleration, clamped to the robot's limits),
//! plus the gripper's actuation time for every close, and every open of closed fingers. Those are
//! [`NominalTimes`], in `ipc-types`, so that the planner takes the same estimate as its prior without knowing the
//! controller.
//!
//! A controller is slower than that in ways an end-effector twin cannot see. Its hidden parameters are drawn from
//! the controller's seed: a slowdown of a few percent per skill, one factor on every transit, and a term per
//! (previous skill, skill) pair of up to 10 % of the skill's nominal time (the joint-space effects the paper
//! measured, its section 4.4). The *expected* duration applies them; an *observed* one multiplies it by
//! `1 + noise`, the noise normal with σ = 2 % by default, drawn from a generator the caller owns.
//!
//! Everything here is a pure function of the cell, the seed and the caller's generator: no clock, no IO.

use ipc_types::PartId;
use ipc_types::cell::Cell;
use ipc_types::execution::to_clock_resolution;
use ipc_types::trajectory::NominalTimes;
use rand::rngs::ChaCha8Rng;
use rand::{Rng, SeedableRng};

/// The default relative standard deviation of an observed duration.
pub const DEFAULT_NOISE_SIGMA: f64 = 0.02;

/// Bounds of the hidden parameters (docs/controller.md: "a few percent", "up to 10 %").
const SLOWDOWN: (f64, f64) = (1.0, 1.05);
const TRANSIT_FACTOR: (f64, f64) = (0.97, 1.08);
const PAIR_TERM_MAX: f64 = 0.10;

/// What the controller knows and the twin does not, drawn once from the controller's seed.
#[derive(Debug, Clone, PartialEq)]
pub struct HiddenParameters {
    /// Factor on each skill's own segments and gripper strokes, by part id.
    pub slowdown: Vec<f64>,
    /// Factor on every transit.
    pub transit_factor: f64,
    /// Seconds added to skill `k` after `j`: `pair_term[j + 1][k]`, row 0 for the first skill of an episode
    /// (after home).
    pub pair_term: Vec<Vec<f64>>,
}

/// The timing of one cell's skills on one (simulated) controller.
#[derive(Debug, Clone)]
pub struct TimingModel {
    nominal: NominalTimes,
    hidden: HiddenParameters,
    noise_sigma: f64,
}

impl TimingModel {
    /// The model of `cell` on the controller whose hidden parameters come from `controller_seed`, with the default
    /// noise.
    pub fn new(cell: &Cell, controller_seed: u64) -> TimingModel {
        let n = cell.part_count();
        let nominal = NominalTimes::new(cell);
        // The draw order is fixed (slowdowns by id, the transit factor, then pair terms row by row) so that a seed
        // names one controller on every platform.
        let mut rng = ChaCha8Rng::seed_from_u64(controller_seed);
        let slowdown = (0..n).map(|_| uniform(&mut rng, SLOWDOWN)).collect();
        let transit_factor = uniform(&mut rng, TRANSIT_FACTOR);
        let pair_term = (0..=n)
            .map(|_| cell.part_ids().map(|k| nominal.skill(k) * uniform(&mut rng, (0.0, PAIR_TERM_MAX))).collect())
            .collect();
        TimingModel {
            nominal,
            hidden: HiddenParameters { slowdown, transit_factor, pair_term },
            noise_sigma: DEFAULT_NOISE_SIGMA,
        }
    }

    /// The same controller with another relative noise (0 for none).
    #[must_use]
    pub fn with_noise(mut self, sigma: f64) -> TimingModel {
        self.noise_sigma = sigma.max(0.0);
        self
    }

    pub fn noise_sigma(&self) -> f64 {
        self.noise_sigma
    }

    pub fn part_count(&self) -> usize {
        self.nominal.part_count()
    }

    /// The twin's own estimate of every skill's time: the cell's nominal times, which this controller stretches.
    pub fn nominal_times(&self) -> &NominalTimes {
        &self.nominal
    }

    pub fn hidden(&self) -> &HiddenParameters {
        &self.hidden
    }

    /// The twin's own estimate of skill `skill` after `prev` (None: the first skill, from home): transit plus the
    /// skill's segments and gripper strokes, without the controller's hidden parameters.
    ///
    /// # Panics
    /// If either id is not a part of the cell the model was made for.
    pub fn nominal(&self, prev: Option<PartId>, skill: PartId) -> f64 {
        self.nominal.after(prev, skill)
    }

    /// The nominal time of the skill's own motion, without the transit into it.
    pub fn skill_nominal(&self, skill: PartId) -> f64 {
        self.nominal.skill(skill)
    }

    /// The nominal time of the transit from the end of `prev` (None: home) to the start of `skill`.
    pub fn transit_nominal(&self, prev: Option<PartId>, skill: PartId) -> f64 {
        self.nominal.transit(prev, skill)
    }

    /// The true expected duration of `skill` after `prev` on this controller.
    pub fn expected(&self, prev: Option<PartId>, skill: PartId) -> f64 {
        let k = skill.index();
        let h = &self.hidden;
        self.nominal.skill(skill) * h.slowdown[k]
            + self.nominal.transit(prev, skill) * h.transit_factor
            + h.pair_term[row(prev)][k]
    }

    /// One observed duration: the expected one times `1 + noise`, the noise drawn from `rng`, on the controller's
    /// clock (to its microsecond: what a bridge measures of it, `ipc_types::execution::measured_duration_s`).
    pub fn sample<R: Rng + ?Sized>(&self, prev: Option<PartId>, skill: PartId, rng: &mut R) -> f64 {
        let expected = self.expected(prev, skill);
        // Never below a tenth of the expected time: a 5-sigma draw must not make a skill free.
        let observed = (expected * (1.0 + self.noise_sigma * standard_normal(rng))).max(0.1 * expected);
        to_clock_resolution(observed)
    }
}

fn row(prev: Option<PartId>) -> usize {
    prev.map_or(0, |p| p.index() + 1)
}

/// A uniform draw in `[lo, hi)`, from the generator's top 53 bits.
fn uniform<R: Rng + ?Sized>(rng: &mut R, (lo, hi): (f64, f64)) -> f64 {
    lo + (hi - lo) * unit(rng)
}

fn unit<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

/// A standard normal draw (Box-Muller), from two uniform draws.
fn standard_normal<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    // 1 - unit is in (0, 1]: the logarithm is finite.
    let u1 = 1.0 - unit(rng);
    let u2 = unit(rng);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::cell::GripperAction;
    use ipc_types::cell::builtin::cranfield;
    use ipc_types::trajectory::Trapezoid;

    fn cell() -> Cell {
        cranfield().unwrap_or_else(|e| panic!("{e}")).cell
    }

    #[test]
    fn a_seed_names_one_controller() {
        let cell = cell();
        let a = TimingModel::new(&cell, 7);
        let b = TimingModel::new(&cell, 7);
        let c = TimingModel::new(&cell, 8);
        assert_eq!(a.hidden(), b.hidden());
        assert_ne!(a.hidden(), c.hidden());
    }

    #[test]
    fn hidden_parameters_stay_within_the_contracts_bounds() {
        let cell = cell();
        let model = TimingModel::new(&cell, 3);
        let h = model.hidden();
        assert!(h.slowdown.iter().all(|s| (1.0..1.05).contains(s)));
        assert!((0.97..1.08).contains(&h.transit_factor));
        for prev in std::iter::once(None).chain(cell.part_ids().map(Some)) {
            for k in cell.part_ids() {
                let term = h.pair_term[row(prev)][k.index()];
                assert!(term >= 0.0 && term <= 0.1 * model.skill_nominal(k) + 1e-12);
                // The true time is the nominal one, biased by a few percent at most.
                let (nominal, expected) = (model.nominal(prev, k), model.expected(prev, k));
                assert!(expected > 0.9 * nominal && expected < 1.25 * nominal, "{prev:?} {k:?}");
            }
        }
    }

    #[test]
    fn a_skill_costs_its_segments_its_strokes_and_the_transit_into_it() {
        let cell = cell();
        let k = PartId(0);
        let skill = cell.skill(k);
        let strokes = skill.waypoints.iter().filter(|w| w.gripper == GripperAction::Close).count();
        let model = TimingModel::new(&cell, 1);
        // At least the gripper strokes (close, then open at the release) and a positive motion time.
        assert!(model.skill_nominal(k) > (2 * strokes) as f64 * cell.gripper.actuation_time - 1e-9);
        // The transit from home is the trapezoid over the straight distance.
        let first = skill.waypoints[0].pose;
        let d = (first.translation.vector - cell.robot.home.translation.vector).norm();
        let t = Trapezoid::new(d, cell.robot.transit_speed, cell.robot.transit_acceleration).duration();
        assert!((model.transit_nominal(None, k) - t).abs() < 1e-12);
        assert!((model.nominal(None, k) - t - model.skill_nominal(k)).abs() < 1e-12);
    }

    #[test]
    fn observations_scatter_around_the_expected_time_by_the_noise() {
        let cell = cell();
        let model = TimingModel::new(&cell, 5);
        let (prev, k) = (Some(PartId(0)), PartId(1));
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let n = 20_000;
        let samples: Vec<f64> = (0..n).map(|_| model.sample(prev, k, &mut rng)).collect();
        let mean = samples.iter().sum::<f64>() / n as f64;
        let sd = (samples.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
        let expected = model.expected(prev, k);
        assert!((mean / expected - 1.0).abs() < 0.002, "mean {mean} expected {expected}");
        assert!((sd / expected - DEFAULT_NOISE_SIGMA).abs() < 0.002, "sd {sd}");
        let quiet = model.clone().with_noise(0.0);
        let measured = quiet.sample(prev, k, &mut rng);
        assert!((measured - expected).abs() <= 0.5e-6, "{measured} {expected}: to the microsecond");
        assert_eq!(measured, ipc_types::execution::to_clock_resolution(measured), "on the clock's grid");
    }
}
