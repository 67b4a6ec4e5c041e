//! The timing model: a posterior of every (previous skill, skill) pair's expected duration.
//!
//! With the twin's prior ([`DurationPrior`]) a pair's time is modelled as the docs/controller.md robot is built:
//! `motion(skill) * skill factor + transit(previous, skill) * transit factor + the pair's own term`. The factors
//! (one per skill on its own motion, one shared by every transit) are what the robot shows and the twin does not;
//! they have a joint Gaussian prior around 1 (the skills' factors share a common part: a robot slower on one skill
//! is likely slower on all), and the pair's own term a prior of spread [`ModelParams::prior_spread`] of the skill's
//! motion. Every measurement of any pair informs the factors, so a pair never measured inherits what its skill and
//! every transit have shown, and posterior draws move the pairs of one skill together ([`Estimates::draw`]).
//!
//! Without the twin there is no geometry to share: a pair's prior is the mean of its skill's other measured pairs,
//! and the draws are independent.

use crate::caches::{TimingCache, Welford};
use crate::rng::SeededRng;

use super::{DurationPrior, ModelParams, pair_index};

/// Pseudo-count of the priors on the noise and (without the twin) on the spread: they weigh as much as this many
/// measurements.
const PRIOR_WEIGHT: f64 = 4.0;

/// The least relative spread the learner ever assumes of a pair around its skill.
const LEAST_SPREAD: f64 = 0.005;

/// The posterior of every pair's expected duration, seconds, by [`pair_index`].
#[derive(Debug, Clone, PartialEq)]
pub struct Estimates {
    pub parts: usize,
    pub mean: Vec<f64>,
    pub sd: Vec<f64>,
    /// Measurements of each pair, over every state.
    pub measured: Vec<u64>,
    /// The estimated relative standard deviation of one measurement.
    pub noise: f64,
    /// The relative spread of a pair around what its skill and the transits predict.
    pub spread: f64,
    /// The measurements behind the posterior, by pair (for what-if posteriors: [`Estimates::with_measured`]).
    pub(super) measurements: Vec<Welford>,
    /// With the twin's prior: the joint posterior of the factors, which draws must respect.
    pub(super) joint: Option<JointPosterior>,
}

/// The factors' posterior and how each pair's time follows from them.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct JointPosterior {
    /// Posterior mean of the factors: each skill's on its own motion (by part id), then the transit factor.
    factor_mean: Vec<f64>,
    /// Lower Cholesky factor of their posterior covariance, row-major.
    factor_chol: Vec<f64>,
    pairs: Vec<PairGivenFactors>,
}

/// A pair's time given the factors: `(motion * skill factor + transit * transit factor) * shrink + measured_part`,
/// plus the pair's own term of standard deviation `own_sd`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PairGivenFactors {
    skill: usize,
    motion_s: f64,
    transit_s: f64,
    /// The share of the pair's time the factors predict (1 when unmeasured, less the more it has been measured).
    shrink: f64,
    /// The share its own measurements give (0 when unmeasured).
    measured_part: f64,
    own_sd: f64,
}

/// A standard normal draw (Box-Muller) from two uniform draws of `rng`.
pub(super) fn standard_normal(rng: &mut SeededRng) -> f64 {
    let u1 = 1.0 - rng.unit();
    let u2 = rng.unit();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

impl Estimates {
    /// The posterior from the shared measurements of `motion` in `timings`, with `prior` (the twin's estimate) or
    /// without (then the prior of a pair is the mean of its skill's other measured pairs, and a pair of a skill
    /// never measured costs nothing: the optimism of knowing nothing).
    pub fn new(
        timings: &TimingCache,
        motion: u64,
        parts: usize,
        prior: Option<&DurationPrior>,
        params: &ModelParams,
    ) -> Estimates {
        let mut measurements = vec![Welford::default(); (parts + 1) * parts];
        for ((last, skill), pooled) in timings.shared_of(motion) {
            if skill.index() >= parts || last.is_some_and(|j| j.index() >= parts) {
                continue;
            }
            measurements[pair_index(parts, last, skill)] = pooled;
        }
        Estimates::from_measurements(measurements, parts, prior, params)
    }

    /// The posterior had the pairs measured as `measurements` (by pair index) say.
    pub fn from_measurements(
        measurements: Vec<Welford>,
        parts: usize,
        prior: Option<&DurationPrior>,
        params: &ModelParams,
    ) -> Estimates {
        let noise = pooled_noise(&measurements, params.prior_noise);
        match prior {
            Some(prior) => with_twin(measurements, parts, prior, noise, params),
            None => without_twin(measurements, parts, noise, params),
        }
    }

    /// The same posterior with `extra` more measurements: (pair, measured seconds).
    pub fn with_measured(
        &self,
        extra: impl IntoIterator<Item = (usize, f64)>,
        prior: Option<&DurationPrior>,
        params: &ModelParams,
    ) -> Estimates {
        let mut measurements = self.measurements.clone();
        for (pair, seconds) in extra {
            if let Some(m) = measurements.get_mut(pair) {
                m.push(seconds);
            }
        }
        Estimates::from_measurements(measurements, self.parts, prior, params)
    }

    fn assemble(
        parts: usize,
        (mean, sd): (Vec<f64>, Vec<f64>),
        measurements: Vec<Welford>,
        noise: f64,
        spread: f64,
        joint: Option<JointPosterior>,
    ) -> Estimates {
        let measured = measurements.iter().map(|m| m.count).collect();
        Estimates { parts, mean, sd, measured, noise, spread, measurements, joint }
    }

    /// The optimistic cost of each pair: mean minus `beta` standard deviations, never below zero.
    pub fn optimistic(&self, beta: f64) -> Vec<f64> {
        self.mean.iter().zip(&self.sd).map(|(m, s)| (m - beta * s).max(0.0)).collect()
    }

    /// One draw of every pair's time from the posterior into `out` (never below 0): with the twin's prior jointly
    /// (one draw of the factors, shared by every pair that depends on them), without it independently.
    pub fn draw(&self, rng: &mut SeededRng, out: &mut [f64]) {
        let Some(joint) = &self.joint else {
            for ((d, m), s) in out.iter_mut().zip(&self.mean).zip(&self.sd) {
                *d = (m + s * standard_normal(rng)).max(0.0);
            }
            return;
        };
        let n = joint.factor_mean.len();
        let unit: Vec<f64> = (0..n).map(|_| standard_normal(rng)).collect();
        let factors: Vec<f64> = (0..n)
            .map(|i| joint.factor_mean[i] + (0..=i).map(|j| joint.factor_chol[i * n + j] * unit[j]).sum::<f64>())
            .collect();
        let transit_factor = factors[n - 1];
        for (d, pair) in out.iter_mut().zip(&joint.pairs) {
            let predicted = pair.motion_s * factors[pair.skill] + pair.transit_s * transit_factor;
            *d = (predicted * pair.shrink + pair.measured_part + pair.own_sd * standard_normal(rng)).max(0.0);
        }
    }
}

/// The relative noise of one measurement, pooled over the pairs measured more than once, with a prior of
/// `prior_noise` weighing as [`PRIOR_WEIGHT`] measurements.
fn pooled_noise(measurements: &[Welford], prior_noise: f64) -> f64 {
    let (mut squares, mut degrees) = (PRIOR_WEIGHT * prior_noise.powi(2), PRIOR_WEIGHT);
    for m in measurements {
        if m.count >= 2 && m.mean > 0.0 {
            squares += m.m2 / m.mean.powi(2);
            degrees += (m.count - 1) as f64;
        }
    }
    (squares / degrees).sqrt()
}

/// The variance of a pair's measured mean: its relative noise on the mean, over the count.
fn variance_of_mean(m: &Welford, noise: f64) -> f64 {
    (noise * m.mean).powi(2) / m.count.max(1) as f64
}

/// The posterior with the twin's geometry: a Bayesian linear model of the factors (see the module's docs), then
/// each pair's own term given them.
fn with_twin(
    measurements: Vec<Welford>,
    parts: usize,
    prior: &DurationPrior,
    noise: f64,
    params: &ModelParams,
) -> Estimates {
    let n = parts + 1;
    let transit = parts;
    let pairs = measurements.len();
    let spread = params.prior_spread;
    let own_variance = |skill: usize| (spread * prior.motion(skill)).powi(2);
    // The factors' prior: around 1; the skills' share a common part and each has its own; the transit's apart.
    let mut prior_cov = vec![0.0; n * n];
    for i in 0..parts {
        for j in 0..parts {
            prior_cov[i * n + j] =
                params.prior_offset_spread.powi(2) + if i == j { params.prior_skill_spread.powi(2) } else { 0.0 };
        }
    }
    prior_cov[transit * n + transit] = params.prior_offset_spread.powi(2);
    let mut precision = spd_inverse(&prior_cov, n);
    let mut weighted = (0..n).map(|i| (0..n).map(|j| precision[i * n + j]).sum()).collect::<Vec<f64>>();
    // Each measured pair: one observation of `motion * skill factor + transit * transit factor`, its variance the
    // pair's own term and the noise on its mean.
    for (p, m) in measurements.iter().enumerate().filter(|(_, m)| m.count > 0) {
        let skill = p % parts;
        let x = [(skill, prior.motion(skill)), (transit, prior.transit(p))];
        let variance = (own_variance(skill) + variance_of_mean(m, noise)).max(1e-12);
        for &(i, xi) in &x {
            weighted[i] += xi * m.mean / variance;
            for &(j, xj) in &x {
                precision[i * n + j] += xi * xj / variance;
            }
        }
    }
    let cov = spd_inverse(&precision, n);
    let factor_mean: Vec<f64> = (0..n).map(|i| (0..n).map(|j| cov[i * n + j] * weighted[j]).sum()).collect();
    let factor_chol = cholesky(&cov, n);
    let mut mean = vec![0.0; pairs];
    let mut sd = vec![0.0; pairs];
    let mut given = Vec::with_capacity(pairs);
    for (p, m) in measurements.iter().enumerate() {
        let skill = p % parts;
        let (motion_s, transit_s) = (prior.motion(skill), prior.transit(p));
        let predicted = motion_s * factor_mean[skill] + transit_s * factor_mean[transit];
        let predicted_variance = motion_s.powi(2) * cov[skill * n + skill]
            + 2.0 * motion_s * transit_s * cov[skill * n + transit]
            + transit_s.powi(2) * cov[transit * n + transit];
        let own = own_variance(skill);
        // The pair's own term given the factors: pulled towards its measurements by their weight against it.
        let (pull, own_given) = if m.count > 0 {
            let of_mean = variance_of_mean(m, noise);
            let pull = if own + of_mean > 0.0 { own / (own + of_mean) } else { 1.0 };
            (pull, pull * of_mean)
        } else {
            (0.0, own)
        };
        let shrink = 1.0 - pull;
        mean[p] = (shrink * predicted + pull * m.mean).max(0.0);
        sd[p] = (shrink.powi(2) * predicted_variance + own_given).max(0.0).sqrt();
        given.push(PairGivenFactors {
            skill,
            motion_s,
            transit_s,
            shrink,
            measured_part: pull * m.mean,
            own_sd: own_given.max(0.0).sqrt(),
        });
    }
    let joint = JointPosterior { factor_mean, factor_chol, pairs: given };
    Estimates::assemble(parts, (mean, sd), measurements, noise, spread, Some(joint))
}

/// The posterior without the twin: each pair's prior is the mean of its skill's other measured pairs (spread
/// estimated from skills measured in at least two pairs), else the mean of every measured pair; a pair of a skill
/// never measured costs nothing while nothing at all is measured.
fn without_twin(measurements: Vec<Welford>, parts: usize, noise: f64, params: &ModelParams) -> Estimates {
    let pairs = measurements.len();
    let skill_of = |p: usize| p % parts.max(1);
    let mut skill_sum = vec![0.0; parts];
    let mut skill_pairs = vec![0usize; parts];
    let measured: Vec<usize> = (0..pairs).filter(|&p| measurements[p].count > 0).collect();
    for &p in &measured {
        skill_sum[skill_of(p)] += measurements[p].mean;
        skill_pairs[skill_of(p)] += 1;
    }
    // Summed in pair order, as before the twin's geometry came in: the pairs of every skill never measured tie at
    // this mean, and a sum grouped otherwise rounds differently and breaks those ties another way.
    let overall_mean = if measured.is_empty() {
        0.0
    } else {
        measured.iter().map(|&p| measurements[p].mean).sum::<f64>() / measured.len() as f64
    };
    // The spread of a pair around the mean of its skill's other pairs, relative to that mean, less what the noise
    // on the pair's own mean explains.
    let (mut squares, mut weight) = (PRIOR_WEIGHT * params.prior_spread.powi(2), PRIOR_WEIGHT);
    for &p in &measured {
        let k = skill_of(p);
        let others_count = skill_pairs[k].saturating_sub(1);
        if others_count == 0 {
            continue;
        }
        let own = measurements[p].mean;
        let others = (skill_sum[k] - own) / others_count as f64;
        if others <= 0.0 {
            continue;
        }
        let relative = (own - others) / others;
        squares += relative.powi(2) * others_count as f64 / skill_pairs[k] as f64
            - noise.powi(2) / measurements[p].count as f64;
        weight += 1.0;
    }
    let spread = (squares / weight).max(LEAST_SPREAD.powi(2)).sqrt();
    let mut mean = vec![0.0; pairs];
    let mut sd = vec![0.0; pairs];
    for p in 0..pairs {
        let k = skill_of(p);
        let m = &measurements[p];
        let (others_count, others_sum) =
            if m.count > 0 { (skill_pairs[k] - 1, skill_sum[k] - m.mean) } else { (skill_pairs[k], skill_sum[k]) };
        let (prior_mean, prior_variance) = if others_count > 0 {
            let mu = others_sum / others_count as f64;
            (mu, (spread * mu).powi(2) * (1.0 + 1.0 / others_count as f64))
        } else {
            (overall_mean, (params.prior_offset_spread * overall_mean).powi(2))
        };
        let (mu, variance) = if m.count > 0 {
            let of_mean = variance_of_mean(m, noise);
            if prior_variance > 0.0 && of_mean > 0.0 {
                let precision = 1.0 / prior_variance + 1.0 / of_mean;
                ((prior_mean / prior_variance + m.mean / of_mean) / precision, 1.0 / precision)
            } else {
                (m.mean, of_mean)
            }
        } else {
            (prior_mean, prior_variance)
        };
        mean[p] = mu.max(0.0);
        sd[p] = variance.max(0.0).sqrt();
    }
    Estimates::assemble(parts, (mean, sd), measurements, noise, spread, None)
}

/// The lower Cholesky factor of the symmetric positive definite `a` (n × n, row-major). A pivot that rounding
/// made non-positive is taken as zero: the direction has no variance left.
fn cholesky(a: &[f64], n: usize) -> Vec<f64> {
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let dot: f64 = (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum();
            if i == j {
                l[i * n + i] = (a[i * n + i] - dot).max(0.0).sqrt();
            } else if l[j * n + j] > 0.0 {
                l[i * n + j] = (a[i * n + j] - dot) / l[j * n + j];
            }
        }
    }
    l
}

/// The inverse of the symmetric positive definite `a` (n × n, row-major), through its Cholesky factor.
fn spd_inverse(a: &[f64], n: usize) -> Vec<f64> {
    let l = cholesky(a, n);
    let mut inverse = vec![0.0; n * n];
    for column in 0..n {
        // Solve L y = e, then Lᵀ x = y.
        let mut y = vec![0.0; n];
        for i in 0..n {
            let rest: f64 = (0..i).map(|k| l[i * n + k] * y[k]).sum();
            let e = if i == column { 1.0 } else { 0.0 };
            y[i] = if l[i * n + i] > 0.0 { (e - rest) / l[i * n + i] } else { 0.0 };
        }
        for i in (0..n).rev() {
            let rest: f64 = (i + 1..n).map(|k| l[k * n + i] * inverse[k * n + column]).sum();
            inverse[i * n + column] = if l[i * n + i] > 0.0 { (y[i] - rest) / l[i * n + i] } else { 0.0 };
        }
    }
    inverse
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_inverse_of_a_small_covariance_is_its_inverse() {
        let a = [4.0, 2.0, 0.6, 2.0, 5.0, 1.0, 0.6, 1.0, 3.0];
        let inverse = spd_inverse(&a, 3);
        for i in 0..3 {
            for j in 0..3 {
                let product: f64 = (0..3).map(|k| a[i * 3 + k] * inverse[k * 3 + j]).sum();
                assert!((product - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12, "{i} {j} {product}");
            }
        }
        let l = cholesky(&a, 3);
        assert_eq!(l[1], 0.0, "lower triangular");
        let back: f64 = (0..3).map(|k| l[2 * 3 + k] * l[3 + k]).sum();
        assert!((back - a[2 * 3 + 1]).abs() < 1e-12);
    }
}
