//! The timing model: a posterior of every (previous skill, skill) pair's expected duration.

use crate::caches::TimingCache;

use super::{DurationPrior, ModelParams, pair_index};

/// Pseudo-count of the priors on the noise and on the spread: they weigh as much as this many measurements.
const PRIOR_WEIGHT: f64 = 4.0;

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
    /// The estimated relative spread of a pair around its skill's offset.
    pub spread: f64,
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
        let n = (parts + 1) * parts;
        let skill_of = |p: usize| p % parts.max(1);
        let mut count = vec![0u64; n];
        let mut mean = vec![0.0; n];
        let mut m2 = vec![0.0; n];
        for ((last, k), w) in timings.shared_of(motion) {
            if k.index() >= parts || last.is_some_and(|j| j.index() >= parts) {
                continue;
            }
            let p = pair_index(parts, last, k);
            (count[p], mean[p], m2[p]) = (w.count, w.mean, w.m2);
        }
        // The noise, relative, pooled over the repeated pairs.
        let (mut ss, mut dof) = (PRIOR_WEIGHT * params.prior_noise.powi(2), PRIOR_WEIGHT);
        for p in 0..n {
            if count[p] >= 2 && mean[p] > 0.0 {
                ss += m2[p] / mean[p].powi(2);
                dof += (count[p] - 1) as f64;
            }
        }
        let noise = (ss / dof).sqrt();
        // Each measured pair's excess over its baseline (the twin's estimate, or nothing), summed per skill.
        let base = |p: usize| prior.map_or(0.0, |pr| pr.by_index(p));
        let measured: Vec<usize> = (0..n).filter(|&p| count[p] > 0).collect();
        let mut excess_sum = vec![0.0; parts];
        let mut pairs_of = vec![0usize; parts];
        for &p in &measured {
            excess_sum[skill_of(p)] += mean[p] - base(p);
            pairs_of[skill_of(p)] += 1;
        }
        // Globally: the relative excess over the twin's estimate (with a prior), or the mean time (without).
        let total_base: f64 = measured.iter().map(|&p| base(p)).sum();
        let total_mean: f64 = measured.iter().map(|&p| mean[p]).sum();
        let global = if prior.is_some() {
            if total_base > 0.0 { total_mean / total_base - 1.0 } else { 0.0 }
        } else if measured.is_empty() {
            0.0
        } else {
            total_mean / measured.len() as f64
        };
        // The scale a relative spread applies to.
        let scale = |p: usize, mu: f64| if prior.is_some() { base(p) } else { mu };
        // The spread of a pair around its skill's offset, from pairs of skills measured in at least two pairs.
        let (mut tt, mut tn) = (PRIOR_WEIGHT * params.prior_spread.powi(2), PRIOR_WEIGHT);
        for &p in &measured {
            let k = skill_of(p);
            let m = pairs_of[k];
            if m < 2 {
                continue;
            }
            let e = mean[p] - base(p);
            let others = (excess_sum[k] - e) / (m - 1) as f64;
            let s = scale(p, base(p) + others);
            if s <= 0.0 {
                continue;
            }
            let r = (e - others) / s;
            tt += r * r * (m - 1) as f64 / m as f64 - noise * noise / count[p] as f64;
            tn += 1.0;
        }
        let spread = (tt / tn).max(0.005f64.powi(2)).sqrt();
        let mut out_mean = vec![0.0; n];
        let mut out_sd = vec![0.0; n];
        for p in 0..n {
            let k = skill_of(p);
            let own = count[p] > 0;
            let (m, sum) =
                if own { (pairs_of[k] - 1, excess_sum[k] - (mean[p] - base(p))) } else { (pairs_of[k], excess_sum[k]) };
            // The prior of this pair, from the other pairs of its skill, else from every measured pair.
            let (mu0, var0) = if m > 0 {
                let mu = base(p) + sum / m as f64;
                (mu, (spread * scale(p, mu)).powi(2) * (1.0 + 1.0 / m as f64))
            } else if prior.is_some() {
                let mu = base(p) * (1.0 + global);
                (mu, (spread.powi(2) + params.prior_offset_spread.powi(2)) * base(p).powi(2))
            } else if measured.is_empty() {
                (0.0, 0.0)
            } else {
                (global, (params.prior_offset_spread * global).powi(2))
            };
            let (mu, var) = if own {
                let sigma2 = (noise * mean[p]).powi(2) / count[p] as f64;
                if var0 > 0.0 && sigma2 > 0.0 {
                    let precision = 1.0 / var0 + 1.0 / sigma2;
                    ((mu0 / var0 + mean[p] / sigma2) / precision, 1.0 / precision)
                } else {
                    (mean[p], sigma2)
                }
            } else {
                (mu0, var0)
            };
            out_mean[p] = mu.max(0.0);
            out_sd[p] = var.max(0.0).sqrt();
        }
        Estimates { parts, mean: out_mean, sd: out_sd, measured: count, noise, spread }
    }

    /// The optimistic cost of each pair: mean minus `beta` standard deviations, never below zero.
    pub fn optimistic(&self, beta: f64) -> Vec<f64> {
        self.mean.iter().zip(&self.sd).map(|(m, s)| (m - beta * s).max(0.0)).collect()
    }
}
