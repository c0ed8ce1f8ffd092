//! `crumple-client bot --expect FILE`: the server's stop line
//! (`{"stopped":{...}}`, see `crumple-server`) that every bot's final state
//! must equal.

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::swarm::SwarmReport;

/// Why an expectation file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ExpectError {
    /// No line of the file is a stop line.
    #[error("no {{\"stopped\":...}} line found")]
    NoStopLine,
}

/// One car of the server's final state.
#[derive(Clone, Debug, PartialEq, Eq, Deserialize)]
pub struct ExpectedCar {
    /// The car.
    pub car: u32,
    /// Hex state digest.
    pub state_digest: String,
    /// Hex mesh digest (positions only; empty: not known).
    pub mesh_digest: String,
    /// Tick of its last change.
    pub last_changed_tick: u64,
}

/// The server's final state.
#[derive(Clone, Debug, PartialEq, Eq, Deserialize)]
pub struct Expected {
    /// The server's last tick.
    pub tick: u64,
    /// Every car.
    pub cars: Vec<ExpectedCar>,
}

#[derive(Deserialize)]
struct Line {
    stopped: Expected,
}

impl Expected {
    /// The last stop line of `text` (a saved server stdout will do).
    pub fn parse(text: &str) -> Result<Self, ExpectError> {
        text.lines()
            .rev()
            .find_map(|l| serde_json::from_str::<Line>(l.trim()).ok())
            .map(|l| l.stopped)
            .ok_or(ExpectError::NoStopLine)
    }

    /// Adds a problem to `report` (and clears `all_converged`) for every bot
    /// whose final state or mesh of a car differs from the server's, and for
    /// every car a bot does not hold.
    pub fn check(&self, report: &mut SwarmReport) {
        let want: BTreeMap<u32, &ExpectedCar> = self.cars.iter().map(|c| (c.car, c)).collect();
        let mut problems = Vec::new();
        for b in &report.bots {
            for (car, c) in &want {
                match b.final_state.get(car) {
                    None => problems.push(format!("{}: holds no state of car {car}", b.name)),
                    Some((_, digest)) if *digest != c.state_digest => problems.push(format!(
                        "{}: car {car} state {digest} != server {}",
                        b.name, c.state_digest
                    )),
                    Some(_) => {}
                }
                if !c.mesh_digest.is_empty() {
                    let mesh = b.final_mesh.get(car).map_or("", String::as_str);
                    if mesh != c.mesh_digest {
                        problems.push(format!(
                            "{}: car {car} mesh {mesh:?} != server {}",
                            b.name, c.mesh_digest
                        ));
                    }
                }
            }
            if b.cars_seen != want.len() as u64 {
                problems.push(format!(
                    "{}: saw {} cars, the server has {}",
                    b.name,
                    b.cars_seen,
                    want.len()
                ));
            }
        }
        if !problems.is_empty() {
            report.all_converged = false;
            report.problems.extend(problems);
        }
    }
}
