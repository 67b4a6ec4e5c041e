//! `available_at = "learned"`: the arrival the planner plans a part for, from what its presence input measured in
//! past assemblies (the journal's `PartArrival` records), assembly by assembly.
//!
//! The planner plans for the mean of the part's measured arrivals: the expected arrival, with which the completion
//! time it minimises is the expected one's first-order estimate, and which moves by 1/n of a new measurement, so
//! that one very late delivery does not reorder every assembly after it. Before any measurement it plans for the
//! cell's `available_at`, 0 (said in the log). The arrivals of assembly e count from assembly e + 1 on, live and in
//! a replay of the journal alike (`arrivals_by_episode`), so a restarted planner plans each assembly as before.

use ipc_types::{Cell, PartId};
use ipc_wire::PlannerPhase;

use crate::journal::Record;

/// What the planner assumes of one learned part for the next assembly.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Assumed {
    pub part: PartId,
    /// Seconds after the assembly's start.
    pub arrival_s: f64,
    /// How many measured arrivals it is the mean of (0: none yet, the cell's `available_at`).
    pub measured: u32,
}

/// The measured arrivals of the cell's learned parts.
#[derive(Debug, Clone, PartialEq)]
pub struct LearnedArrivals {
    /// By part id: None for a part whose arrival is not learned; else its measurements so far.
    measured: Vec<Option<Vec<f64>>>,
    fallback: Vec<f64>,
}

impl LearnedArrivals {
    pub fn of(cell: &Cell) -> LearnedArrivals {
        LearnedArrivals {
            measured: cell.parts.iter().map(|p| p.learned_arrival.then(Vec::new)).collect(),
            fallback: cell.parts.iter().map(|p| p.available_at).collect(),
        }
    }

    /// Whether any part's arrival is learned (else the cell's supply holds, unchanged).
    pub fn any(&self) -> bool {
        self.measured.iter().any(Option::is_some)
    }

    /// Takes in measured arrivals; those of parts whose arrival is not learned are only kept in the journal.
    pub fn add(&mut self, arrivals: impl IntoIterator<Item = (PartId, f64)>) {
        for (part, t) in arrivals {
            if let Some(Some(list)) = self.measured.get_mut(part.index()) {
                list.push(t);
            }
        }
    }

    /// The arrivals to plan the next assembly for, by part id (the cell's for parts not learned), and what was
    /// assumed of each learned part.
    pub fn supply(&self) -> (Vec<f64>, Vec<Assumed>) {
        let mut arrivals = self.fallback.clone();
        let mut assumed = Vec::new();
        for (i, list) in self.measured.iter().enumerate() {
            let (Some(list), Ok(id)) = (list, u8::try_from(i)) else { continue };
            let arrival_s =
                if list.is_empty() { self.fallback[i] } else { list.iter().sum::<f64>() / list.len() as f64 };
            arrivals[i] = arrival_s;
            let measured = u32::try_from(list.len()).unwrap_or(u32::MAX);
            assumed.push(Assumed { part: PartId(id), arrival_s, measured });
        }
        (arrivals, assumed)
    }
}

/// The journal's measured arrivals by physical episode (index 0: episode 1), the episode in progress last.
pub fn arrivals_by_episode(records: &[Record]) -> Vec<Vec<(PartId, f64)>> {
    let mut out = vec![Vec::new()];
    for r in records {
        match r {
            Record::EpisodeEnd { phase: PlannerPhase::Robot, .. } => out.push(Vec::new()),
            _ => {
                if let (Some(arrival), Some(last)) = (r.part_arrival(), out.last_mut()) {
                    last.push(arrival);
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::journal::RequestId;

    #[test]
    fn a_learned_part_is_planned_for_the_mean_of_its_measurements_and_zero_before_any() {
        let mut cell = ipc_types::cell::builtin::cranfield().unwrap().cell;
        cell.parts[6].learned_arrival = true;
        cell.parts[2].available_at = 12.0;
        let mut learned = LearnedArrivals::of(&cell);
        assert!(learned.any());
        let (arrivals, assumed) = learned.supply();
        assert_eq!((arrivals[6], arrivals[2]), (0.0, 12.0));
        assert_eq!(assumed, vec![Assumed { part: PartId(6), arrival_s: 0.0, measured: 0 }]);
        learned.add([(PartId(6), 40.0), (PartId(2), 99.0)]);
        learned.add([(PartId(6), 60.0)]);
        let (arrivals, assumed) = learned.supply();
        assert_eq!((arrivals[6], arrivals[2]), (50.0, 12.0), "a part not learned keeps the cell's");
        assert_eq!(assumed[0].measured, 2);
        assert!(!LearnedArrivals::of(&ipc_types::cell::builtin::cranfield().unwrap().cell).any());
    }

    #[test]
    fn the_journal_gives_each_episode_its_arrivals_the_one_in_progress_last() {
        let arrival = |t| Record::PartArrival { request_id: RequestId(1), part: PartId(6), arrival_s: t };
        let end = |episode| Record::EpisodeEnd { phase: PlannerPhase::Robot, episode };
        let twin = Record::EpisodeEnd { phase: PlannerPhase::Twin, episode: 1 };
        let records = [twin, arrival(3.0), end(1), end(2), arrival(5.0), arrival(7.0)];
        let by = arrivals_by_episode(&records);
        assert_eq!(by, vec![vec![(PartId(6), 3.0)], vec![], vec![(PartId(6), 5.0), (PartId(6), 7.0)]]);
    }
}
