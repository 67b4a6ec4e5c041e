//! The supply of the assembly in progress as the robot side knows it: the cell's `available_at`, changed by the
//! operators' `twinplan supply late|arrived` for one assembly, carried in every skill's request so that the bridge
//! holds the skill until its part is there, and shown in the status.
//!
//! A change reaches the learning at its next choice (`PhysicalTwin::supply_changes`), counted from the learning's
//! clock then. While the bridge holds a skill for its part nothing runs, so a change is taken then too and the
//! bridge hears of it at once, counted from the bridge's own clock of the assembly; the learning takes it as that
//! skill's execution returns, before it counts the skill's wait, where a replay of the journal puts it too.

use ipc_types::{AssemblyState, PartId};
use planner::supply::SupplyChange;

use super::{BridgeRobot, BridgeRobotError};

/// The arrivals of the assembly in progress, and the changes the learning has not taken yet.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveSupply {
    /// The cell's `available_at`, by part id.
    cell: Vec<f64>,
    /// This assembly's: the cell's with the operators' changes, seconds after its start.
    arrivals: Vec<f64>,
    /// The physical episode `arrivals` belong to.
    episode: u64,
    /// Parts whose arrival an operator changed in this assembly, and of those the ones said arrived.
    changed: AssemblyState,
    arrived: AssemblyState,
    /// Parts whose kit signals them (`present_input`): the bridge waits for the input, not for a time.
    signalled: AssemblyState,
    /// Taken and not yet given to the learning, in the order taken.
    pub due: Vec<SupplyChange>,
    /// The request the bridge last said it holds for its part (logged once).
    held: Option<u64>,
}

impl LiveSupply {
    pub fn of(cell: &ipc_types::Cell) -> LiveSupply {
        let arrivals: Vec<f64> = cell.parts.iter().map(|p| p.available_at).collect();
        let signalled = cell
            .part_ids()
            .filter(|&k| cell.part(k).present_input.is_some())
            .fold(AssemblyState::EMPTY, AssemblyState::with);
        LiveSupply {
            cell: arrivals.clone(),
            arrivals,
            episode: 0,
            changed: AssemblyState::EMPTY,
            arrived: AssemblyState::EMPTY,
            signalled,
            due: Vec::new(),
            held: None,
        }
    }

    /// The arrivals each assembly starts from (the cell's, with the learned parts' expected ones), from the next
    /// assembly on.
    pub fn set_planned(&mut self, arrivals: Vec<f64>) {
        self.cell = arrivals;
    }

    /// When `part` is in its kit in this assembly, seconds after its start.
    pub fn arrival(&self, part: PartId) -> f64 {
        self.arrivals.get(part.index()).copied().unwrap_or(0.0)
    }

    /// What an `execute` of `part` tells the bridge of the part's arrival: when it is expected; for a part whose kit
    /// signals it, only that an operator said it is there (None until then). The bridge waits for a signalled part's
    /// input whatever time is expected, so the one word it takes instead is an operator's "arrived": the part is in
    /// its kit though its input is low (a sensor stuck or unplugged), and the skill runs.
    pub fn request_arrival(&self, part: PartId) -> Option<f64> {
        if !self.signalled.contains(part) {
            Some(self.arrival(part))
        } else {
            self.arrived.contains(part).then(|| self.arrival(part))
        }
    }

    /// A new assembly starts from the cell's supply.
    fn start(&mut self, episode: u64) {
        if self.episode != episode {
            self.episode = episode;
            self.arrivals.clone_from(&self.cell);
            self.changed = AssemblyState::EMPTY;
            self.arrived = AssemblyState::EMPTY;
        }
    }

    /// `change` taken `now_s` seconds into the assembly.
    fn apply(&mut self, change: SupplyChange, now_s: f64) {
        if let Some(slot) = self.arrivals.get_mut(change.part.index()) {
            *slot = now_s + change.eta_s;
            self.changed = self.changed.with(change.part);
            self.arrived =
                if change.arrived() { self.arrived.with(change.part) } else { self.arrived.without(change.part) };
        }
    }
}

impl BridgeRobot {
    /// The changes due to the learning, `elapsed_s` into the assembly on its clock: from then on the bridge is
    /// told the arrivals they make.
    pub(super) fn supply_due(&mut self, elapsed_s: f64) -> Vec<SupplyChange> {
        self.supply.start(self.episode);
        let due = std::mem::take(&mut self.supply.due);
        for change in &due {
            self.supply.apply(*change, elapsed_s);
        }
        self.publish_supply();
        due
    }

    /// The bridge holds request `id` until `part` is in its kit, `bridge_elapsed_s` into the assembly on its clock:
    /// the operators' supply changes are taken now, and the next request carries them.
    pub(super) fn held_for_part(
        &mut self,
        known: &planner::learning::LearningState,
        id: u64,
        part: PartId,
        bridge_elapsed_s: f64,
        detail: &str,
    ) -> Result<(), BridgeRobotError> {
        if self.supply.held != Some(id) {
            self.supply.held = Some(id);
            tracing::info!(request = id, part = %self.part_name(part), %detail, "the bridge holds the skill for its part");
        }
        ipc_services::supervision::alive();
        let before = self.operators.supply_pending.len();
        self.desk.serve(&mut self.operators, &self.journal, known, false, true)?;
        // Taken while the skill is out: the learning takes them as the skill's execution returns, as a replay of
        // the journal does (`replay_choice`).
        let taken: Vec<SupplyChange> = self.operators.supply_pending.drain(before..).map(|(c, _)| c).collect();
        for change in &taken {
            self.supply.apply(*change, bridge_elapsed_s);
        }
        if !taken.is_empty() {
            self.publish_supply();
        }
        self.supply.due.extend(taken);
        if self.terminated() {
            return Err(BridgeRobotError::Terminated);
        }
        Ok(())
    }

    /// The arrivals the next assemblies start from (`available_at = "learned"`'s expected ones among them).
    pub fn plan_supply(&mut self, arrivals: Vec<f64>) {
        self.supply.set_planned(arrivals);
    }

    pub(super) fn publish_supply(&self) {
        let (changed, arrived) = (self.supply.changed, self.supply.arrived);
        let arrivals = self.supply.arrivals.clone();
        self.desk.board().supply(&arrivals, changed, arrived);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_change_holds_for_its_assembly_and_the_next_starts_from_the_cell() {
        let mut live = LiveSupply {
            cell: vec![0.0, 30.0],
            arrivals: vec![0.0, 30.0],
            episode: 0,
            changed: AssemblyState::EMPTY,
            arrived: AssemblyState::EMPTY,
            signalled: AssemblyState(0b10),
            due: Vec::new(),
            held: None,
        };
        live.start(1);
        assert_eq!(live.request_arrival(PartId(0)), Some(0.0), "a part without a signal: its expected arrival");
        assert_eq!(live.request_arrival(PartId(1)), None, "a signalled part: nothing until an operator's word");
        live.apply(SupplyChange { part: PartId(0), eta_s: 40.0 }, 10.0);
        assert_eq!((live.arrival(PartId(0)), live.arrival(PartId(1))), (50.0, 30.0));
        live.apply(SupplyChange { part: PartId(1), eta_s: 0.0 }, 12.0);
        assert_eq!(
            (live.arrival(PartId(1)), live.changed, live.arrived),
            (12.0, AssemblyState(0b11), AssemblyState(0b10))
        );
        assert_eq!(live.request_arrival(PartId(1)), Some(12.0), "said arrived: the bridge runs it");
        live.start(1);
        assert_eq!(live.arrival(PartId(0)), 50.0, "the same assembly keeps its changes");
        live.start(2);
        assert_eq!(
            (live.arrivals.clone(), live.changed, live.arrived),
            (vec![0.0, 30.0], AssemblyState::EMPTY, AssemblyState::EMPTY)
        );
    }
}
