//! Each skill's rule in words, read off its keys: the parts it needs, the parts that block it, and combinations
//! only where those two do not say it all.
//!
//! The rule describes the keys the map evaluated (the states that occur): `needs` is what every successful key
//! holds, `blocked_by` what none holds, and each failing key that has both right gets the smallest combination of
//! its other parts that no successful key shares (found greedily: drop a part while the combination still excludes
//! every success). So "pendulum needs shaft; fails if round_peg_left or round_peg_right is in place" is read from
//! the physics, not written by anyone.

use std::collections::BTreeMap;

use ipc_types::{AssemblyState, Outcome, PartId};

use super::KeyMap;

/// One part of a combination: in place or not.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct Literal {
    pub part: PartId,
    pub in_place: bool,
}

/// What the keys of one skill say.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Rule {
    /// It succeeds with `needs` in place and none of `blocked_by`, except in the combinations of `also_fails`.
    Succeeds { needs: AssemblyState, blocked_by: AssemblyState, also_fails: Vec<Vec<Literal>> },
    /// No key succeeds: how most of them fail.
    Never { most_common: Outcome, of: usize },
    /// Its keys were not evaluated (a limit stopped them).
    Unknown,
}

impl KeyMap {
    /// The rule of every skill, in part order.
    pub fn rules(&self) -> Vec<(PartId, Rule)> {
        self.keys
            .iter()
            .enumerate()
            .map(|(i, keys)| {
                let skill = PartId(u8::try_from(i).unwrap_or(u8::MAX));
                let outcomes = keys.iter().map(|(key, e)| (*key, e.outcome)).collect();
                (skill, rule_of(&outcomes, self.locality.skill_set(skill), skill))
            })
            .collect()
    }
}

/// The rule of `skill` from the outcomes of its keys (states masked by its interaction set `set`, or any states:
/// they are masked here); the report reads one from a journal's answers this way.
pub fn rule_of(outcomes: &BTreeMap<AssemblyState, Outcome>, set: AssemblyState, skill: PartId) -> Rule {
    let others = set.without(skill);
    if outcomes.is_empty() {
        return Rule::Unknown;
    }
    let successes: Vec<u128> = outcomes.iter().filter(|(_, o)| o.is_success()).map(|(k, _)| k.0 & others.0).collect();
    if successes.is_empty() {
        let mut by_outcome: BTreeMap<u8, usize> = BTreeMap::new();
        for o in outcomes.values() {
            *by_outcome.entry(o.code()).or_insert(0) += 1;
        }
        let (code, _) = by_outcome.iter().fold((0, 0), |best, (&c, &n)| if n > best.1 { (c, n) } else { best });
        return Rule::Never { most_common: Outcome::from_code(code).unwrap_or(Outcome::Error), of: outcomes.len() };
    }
    let needs = successes.iter().fold(others.0, |all, k| all & k);
    let blocked_by = others.0 & !successes.iter().fold(0, |any, k| any | k);
    let free = others.0 & !needs & !blocked_by;
    let mut also_fails: Vec<Vec<Literal>> = Vec::new();
    for (key, _) in outcomes.iter().filter(|(_, o)| !o.is_success()) {
        let k = key.0 & others.0;
        if k & needs != needs || k & blocked_by != 0 {
            continue;
        }
        let mut term: Vec<Literal> =
            AssemblyState(free).parts().map(|part| Literal { part, in_place: k & (1 << part.0) != 0 }).collect();
        let excludes_every_success =
            |term: &[Literal]| successes.iter().all(|s| !term.iter().all(|l| (s & (1 << l.part.0) != 0) == l.in_place));
        // Parts in place first: "fails when A and B are in place" reads better than naming what is missing.
        let order: Vec<usize> = (0..term.len()).rev().collect();
        for i in order {
            let mut shorter = term.clone();
            shorter.remove(i);
            if excludes_every_success(&shorter) {
                term = shorter;
            }
        }
        if !also_fails.iter().any(|t| t.iter().all(|l| term.contains(l))) {
            also_fails.retain(|t| !term.iter().all(|l| t.contains(l)));
            also_fails.push(term);
        }
    }
    also_fails.sort();
    Rule::Succeeds { needs: AssemblyState(needs), blocked_by: AssemblyState(blocked_by), also_fails }
}

impl Rule {
    /// The rule as a worker reads it: "pendulum needs shaft; fails if round_peg_left or round_peg_right is in
    /// place".
    pub fn words(&self, skill: &str, name: &dyn Fn(PartId) -> String) -> String {
        let list = |set: AssemblyState, join: &str| {
            let names: Vec<String> = set.parts().map(name).collect();
            match names.as_slice() {
                [] => String::new(),
                [one] => one.clone(),
                [rest @ .., last] => format!("{} {join} {last}", rest.join(", ")),
            }
        };
        match self {
            Rule::Unknown => format!("{skill}: not known (its keys were not all tried)"),
            Rule::Never { most_common, of } => format!("{skill} never succeeds (mostly {most_common}, {of} keys)"),
            Rule::Succeeds { needs, blocked_by, also_fails } => {
                let mut words = if needs.count() == 0 {
                    format!("{skill} needs nothing before it")
                } else {
                    format!("{skill} needs {}", list(*needs, "and"))
                };
                if blocked_by.count() > 0 {
                    words.push_str(&format!("; fails if {} is in place", list(*blocked_by, "or")));
                }
                for term in also_fails {
                    let placed = term.iter().filter(|l| l.in_place).fold(AssemblyState::EMPTY, |s, l| s.with(l.part));
                    let missing = term.iter().filter(|l| !l.in_place).fold(AssemblyState::EMPTY, |s, l| s.with(l.part));
                    let clause = match (placed.count(), missing.count()) {
                        (_, 0) => format!("also fails with {} in place", list(placed, "and")),
                        (0, _) => format!("also fails unless {} is in place", list(missing, "or")),
                        _ => format!(
                            "also fails with {} in place unless {} is too",
                            list(placed, "and"),
                            list(missing, "or")
                        ),
                    };
                    words.push_str("; ");
                    words.push_str(&clause);
                }
                words
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn keys(table: &[(u128, bool)]) -> BTreeMap<AssemblyState, Outcome> {
        table
            .iter()
            .map(|&(k, ok)| (AssemblyState(k), if ok { Outcome::Success } else { Outcome::Collision }))
            .collect()
    }

    /// The skill is part 3, its set parts 0 to 3.
    fn rule(outcomes: &BTreeMap<AssemblyState, Outcome>, others: AssemblyState) -> Rule {
        rule_of(outcomes, AssemblyState(others.0 | 1 << 3), PartId(3))
    }

    fn name(p: PartId) -> String {
        ["shaft", "left", "right", "cover"][p.index()].to_string()
    }

    #[test]
    fn needs_and_blockers_are_read_off_the_keys() {
        // Parts 0 (shaft), 1, 2 (pegs); succeeds with the shaft and neither peg.
        let table: Vec<(u128, bool)> = (0..8).map(|k| (k, k == 0b001)).collect();
        let r = rule(&keys(&table), AssemblyState(0b111));
        assert_eq!(r, Rule::Succeeds { needs: AssemblyState(1), blocked_by: AssemblyState(0b110), also_fails: vec![] });
        assert_eq!(r.words("pendulum", &name), "pendulum needs shaft; fails if left or right is in place");
    }

    #[test]
    fn a_combination_is_named_only_where_needs_and_blockers_do_not_say_it_all() {
        // Succeeds with the shaft unless both pegs are in place.
        let table: Vec<(u128, bool)> = (0..8).map(|k| (k, k & 1 == 1 && k & 0b110 != 0b110)).collect();
        let r = rule(&keys(&table), AssemblyState(0b111));
        let Rule::Succeeds { needs, blocked_by, also_fails } = &r else { panic!("{r:?}") };
        assert_eq!((*needs, *blocked_by), (AssemblyState(1), AssemblyState(0)));
        let both = vec![Literal { part: PartId(1), in_place: true }, Literal { part: PartId(2), in_place: true }];
        assert_eq!(also_fails, &vec![both]);
        assert_eq!(r.words("pendulum", &name), "pendulum needs shaft; also fails with left and right in place");
    }

    #[test]
    fn a_skill_without_success_says_how_it_fails() {
        let r = rule(&keys(&[(0, false), (1, false)]), AssemblyState(1));
        assert_eq!(r, Rule::Never { most_common: Outcome::Collision, of: 2 });
        assert_eq!(rule(&BTreeMap::new(), AssemblyState(1)), Rule::Unknown);
    }
}
