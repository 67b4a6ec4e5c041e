//! `twinplan supply late|arrived`: an operator's word on a part's supply for the assembly in progress. The planner
//! takes it between two skills (or while the bridge holds the next skill for its part), journals it before it
//! answers, and plans the rest of the assembly with it.

use anyhow::anyhow;
use ipc_wire::OperatorQuery;
use serde_json::json;

use super::{ask_planner, load_cell, part_list};
use crate::Outcome;
use crate::cli::{Global, SupplyArgs, SupplyCommand};
use crate::exit::Failure;
use crate::output::emit;

pub fn supply(global: &Global, args: &SupplyArgs) -> Outcome {
    let (loaded, _) = load_cell(global)?;
    let cell = &loaded.cell;
    let (part, eta) = match &args.command {
        SupplyCommand::Late { part, eta } => (part, Some(*eta)),
        SupplyCommand::Arrived { part } => (part, None),
    };
    let part = match part_list(cell, part, "--part")?.as_slice() {
        [k] => *k,
        _ => return Err(Failure::BadInput(anyhow!("--part {part:?}: name exactly one part"))),
    };
    let query = match eta {
        Some(eta) if !eta.is_finite() => {
            return Err(Failure::BadInput(anyhow!("--eta {eta}: not a finite number of seconds")));
        }
        Some(eta) if eta < 0.0 => {
            return Err(Failure::BadInput(anyhow!("--eta {eta}: negative; seconds from now, 0 or more")));
        }
        Some(eta_s) => OperatorQuery::SupplyLate { part, eta_s },
        None => OperatorQuery::SupplyArrived { part },
    };
    let answer = ask_planner(global, &args.operator, cell, &query)?;
    let name = &cell.part(part).name;
    let doc = json!({"part": name, "arrived": eta.is_none(), "eta_s": eta.unwrap_or(0.0),
                     "accepted": answer.accepted, "detail": answer.detail});
    emit(global, &doc, |_| println!("{}", answer.detail))?;
    if answer.accepted { Ok(()) } else { Err(Failure::shown(Failure::Refused(anyhow!("{}", answer.detail)))) }
}
