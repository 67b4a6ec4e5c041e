//! A run's per-episode CSV (`runs/<strategy>-<variant>-<run>.csv`): one row type writes it and reads it back, so
//! the header the experiment writes and the columns the figures read are the same names by construction.
//!
//! Numbers are written with four decimals and an absent value as an empty field; a reader finds its columns by
//! name, so it does not care about their order or about columns it does not know.

use serde::{Deserialize, Serialize};

/// Which kind of episode a row is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Phase {
    Twin,
    Physical,
}

/// One row of a run's CSV, the column names being the field names. A twin episode leaves the physical columns
/// empty.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRow {
    pub phase: Phase,
    /// Twin episodes are counted from 1 over the whole run, physical ones from 1 over phase 2.
    pub episode: u64,
    /// For a twin episode the physical episode it followed (0: before phase 2); for a physical one, itself.
    pub physical_episode: u64,
    pub failures: u32,
    /// 1 for a valid (twin) or completed (physical) sequence, else 0.
    pub valid: u8,
    #[serde(with = "four_decimals")]
    pub total_time_s: Option<f64>,
    #[serde(with = "four_decimals")]
    pub reward: Option<f64>,
    #[serde(with = "four_decimals")]
    pub greedy_expected_time_s: Option<f64>,
    #[serde(with = "four_decimals")]
    pub greedy_discounted_time_s: Option<f64>,
    #[serde(with = "four_decimals")]
    pub regret_pct: Option<f64>,
    #[serde(with = "four_decimals")]
    pub stop_p_within: Option<f64>,
    #[serde(with = "four_decimals")]
    pub estimated_regret_pct: Option<f64>,
}

/// An optional number as the CSV holds it: four decimals, which is what the figures need and what the files have
/// always held. Reading through this module also makes a missing column an error: serde
/// would otherwise take an absent `Option` field for `None`.
mod four_decimals {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(value: &Option<f64>, serializer: S) -> Result<S::Ok, S::Error> {
        match value {
            Some(x) => serializer.serialize_str(&format!("{x:.4}")),
            None => serializer.serialize_none(),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<Option<f64>, D::Error> {
        Option::<f64>::deserialize(deserializer)
    }
}

/// `rows` as CSV text, the header first.
pub fn write(rows: &[EpisodeRow]) -> Result<String, csv::Error> {
    let mut writer = csv::Writer::from_writer(Vec::new());
    for row in rows {
        writer.serialize(row)?;
    }
    let bytes = writer.into_inner().map_err(|e| csv::Error::from(e.into_error()))?;
    // Every field is a number, a phase name or empty: the text is ASCII.
    String::from_utf8(bytes).map_err(|e| csv::Error::from(std::io::Error::new(std::io::ErrorKind::InvalidData, e)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn twin(episode: u64, failures: u32) -> EpisodeRow {
        EpisodeRow {
            phase: Phase::Twin,
            episode,
            physical_episode: 0,
            failures,
            valid: 0,
            total_time_s: None,
            reward: None,
            greedy_expected_time_s: None,
            greedy_discounted_time_s: None,
            regret_pct: None,
            stop_p_within: None,
            estimated_regret_pct: None,
        }
    }

    #[test]
    fn rows_are_written_with_their_names_as_the_header_and_read_back_by_name() {
        let physical = EpisodeRow {
            phase: Phase::Physical,
            physical_episode: 1,
            valid: 1,
            total_time_s: Some(75.25),
            reward: Some(-75.25),
            regret_pct: Some(0.123_456),
            ..twin(1, 0)
        };
        let text = write(&[twin(1, 3), physical]).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            text,
            "phase,episode,physical_episode,failures,valid,total_time_s,reward,greedy_expected_time_s,\
             greedy_discounted_time_s,regret_pct,stop_p_within,estimated_regret_pct\n\
             twin,1,0,3,0,,,,,,,\n\
             physical,1,1,0,1,75.2500,-75.2500,,,0.1235,,\n"
        );
        let back: Vec<EpisodeRow> = csv::Reader::from_reader(text.as_bytes())
            .deserialize()
            .collect::<Result<_, _>>()
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(back[0], twin(1, 3));
        assert_eq!(back[1].regret_pct, Some(0.1235), "four decimals");
        assert_eq!(back[1].total_time_s, Some(75.25));
    }
}
