//! The simulated cell's kits: when each part that has a `present_input` is in its kit, shown on that digital input
//! of the controller (RTDE `actual_digital_input_bits`), sans-IO.
//!
//! Each move home (a program named `home_...` that completes) starts a kit cycle, as the planner's move home starts
//! an assembly: every kit is empty, and each part's input rises at its arrival after the move home ended, and falls
//! when the part's skill completes (the gripper took it). Before the first move home the cycle starts at the
//! controller's time 0.
//!
//! The arrival is the cell's `available_at` (`fixed`), or that plus a delay drawn for each part of each cycle
//! (`random`): late with probability `late_probability`, by an exponentially distributed delay of mean
//! `late_mean_s` (a supplier's lateness has no memory: a part already late is as likely to come in the next second
//! as a punctual one was). Two draws per part and cycle, in part order, from a seed of its own, so a cycle's
//! arrivals are a function of the seed and the cycle's number alone.

use ipc_types::cell::Cell;
use ipc_types::{AssemblyState, PartId};
use rand::rngs::ChaCha8Rng;
use rand::{Rng, SeedableRng};

/// How the simulated supply brings parts.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Arrivals {
    /// At the cell's `available_at`.
    #[default]
    Fixed,
    /// At the cell's `available_at`, each part of each cycle late with `late_probability` by an exponential delay
    /// of mean `late_mean_s`, drawn from `seed`.
    Random { seed: u64, late_probability: f64, late_mean_s: f64 },
}

impl Arrivals {
    /// The default spread of `--arrivals random`: a part in three late, by half a minute on average.
    pub const LATE_PROBABILITY: f64 = 0.3;
    pub const LATE_MEAN_S: f64 = 30.0;
}

/// One part that signals its presence.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Signalled {
    part: PartId,
    input: u8,
    available_at: f64,
}

#[derive(Debug)]
pub struct Kits {
    parts: Vec<Signalled>,
    arrivals: Arrivals,
    rng: ChaCha8Rng,
    /// The cycle (0 before the first move home), when it started, and each signalled part's arrival in it,
    /// seconds after its start.
    cycle: u64,
    start: f64,
    due: Vec<f64>,
    /// Parts taken from their kits in this cycle.
    picked: AssemblyState,
}

impl Kits {
    pub fn new(cell: &Cell, arrivals: Arrivals) -> Kits {
        let parts = cell
            .parts
            .iter()
            .enumerate()
            .filter_map(|(i, p)| {
                let part = PartId(u8::try_from(i).ok()?);
                p.present_input.map(|input| Signalled { part, input, available_at: p.available_at })
            })
            .collect();
        let seed = match arrivals {
            Arrivals::Random { seed, .. } => seed,
            Arrivals::Fixed => 0,
        };
        let mut kits = Kits {
            parts,
            arrivals,
            rng: ChaCha8Rng::seed_from_u64(seed),
            cycle: 0,
            start: 0.0,
            due: Vec::new(),
            picked: AssemblyState::EMPTY,
        };
        kits.draw();
        kits
    }

    fn draw(&mut self) {
        let mut due = Vec::with_capacity(self.parts.len());
        for p in &self.parts {
            let delay = match self.arrivals {
                Arrivals::Fixed => 0.0,
                Arrivals::Random { late_probability, late_mean_s, .. } => {
                    let (late, u) = (unit(&mut self.rng), unit(&mut self.rng));
                    if late < late_probability { -late_mean_s * (1.0 - u).ln() } else { 0.0 }
                }
            };
            due.push(p.available_at + delay);
        }
        self.due = due;
    }

    /// A move home ended at controller time `at`: the next cycle starts, every kit empty.
    pub fn new_cycle(&mut self, at: f64) {
        self.cycle += 1;
        self.start = at;
        self.picked = AssemblyState::EMPTY;
        self.draw();
    }

    /// `part`'s skill completed: its kit is empty for the rest of the cycle.
    pub fn picked(&mut self, part: PartId) {
        self.picked = self.picked.with(part);
    }

    /// The digital inputs at controller time `t` (bit n = input n).
    pub fn inputs(&self, t: f64) -> u64 {
        self.parts
            .iter()
            .zip(&self.due)
            .filter(|(p, due)| !self.picked.contains(p.part) && t >= self.start + **due)
            .fold(0, |bits, (p, _)| bits | 1 << p.input)
    }

    /// The cycle in progress, and each signalled part's arrival in it (seconds after the cycle's start).
    pub fn cycle(&self) -> (u64, Vec<(PartId, f64)>) {
        (self.cycle, self.parts.iter().map(|p| p.part).zip(self.due.iter().copied()).collect())
    }
}

fn unit(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::cell::builtin::cranfield;

    fn cell() -> Cell {
        let mut cell = cranfield().unwrap().cell;
        cell.parts[1].present_input = Some(4);
        cell.parts[1].available_at = 20.0;
        cell.parts[2].present_input = Some(9);
        cell
    }

    #[test]
    fn an_input_rises_at_its_arrival_after_each_move_home_and_falls_when_its_part_is_taken() {
        let mut kits = Kits::new(&cell(), Arrivals::Fixed);
        assert_eq!(kits.inputs(0.0), 1 << 9, "part 2 is there from the start, part 1 not yet");
        assert_eq!(kits.inputs(20.0), 1 << 9 | 1 << 4);
        kits.picked(PartId(1));
        assert_eq!(kits.inputs(25.0), 1 << 9);
        kits.new_cycle(100.0);
        assert_eq!(kits.inputs(110.0), 1 << 9, "the next cycle counts from its move home");
        assert_eq!(kits.inputs(120.0), 1 << 9 | 1 << 4);
        assert_eq!(kits.cycle(), (1, vec![(PartId(1), 20.0), (PartId(2), 0.0)]));
    }

    #[test]
    fn random_arrivals_are_never_early_follow_the_seed_and_are_late_about_as_often_as_declared() {
        let random = |seed| Arrivals::Random { seed, late_probability: 0.3, late_mean_s: 30.0 };
        let cycles = |seed| {
            let mut kits = Kits::new(&cell(), random(seed));
            (0..2000)
                .map(|i| {
                    kits.new_cycle(f64::from(i) * 1000.0);
                    kits.cycle().1
                })
                .collect::<Vec<_>>()
        };
        let (a, b, c) = (cycles(7), cycles(7), cycles(8));
        assert_eq!(a, b);
        assert_ne!(a, c);
        let delays: Vec<f64> = a.iter().map(|cycle| cycle[0].1 - 20.0).collect();
        assert!(delays.iter().all(|d| *d >= 0.0));
        let late: Vec<f64> = delays.iter().copied().filter(|d| *d > 0.0).collect();
        let share = late.len() as f64 / delays.len() as f64;
        assert!((share - 0.3).abs() < 0.04, "{share}");
        let mean = late.iter().sum::<f64>() / late.len() as f64;
        assert!((mean - 30.0).abs() < 4.0, "{mean}");
    }
}
