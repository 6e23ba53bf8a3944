//! How a flight ended, as one value: what `fly`, the flight tests and `test` compare, and what
//! summary.json and the test records say (serialised as the strings they always said).

use serde::{Serialize, Serializer};

/// How a flight ended.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum FlightOutcome {
    /// Flown to the end: landed and disarmed ("completed").
    Completed,
    /// The plant reported a crash and nothing more precise was said ("crashed").
    Crashed,
    /// Went wrong, with the reason in one line (a crash's words, a timeout, a refusal).
    Failed(String),
    /// Not known: the flight was not followed to an end ("unknown").
    #[default]
    Unknown,
}

impl FlightOutcome {
    /// From what following a flight gave: `None` when it was not followed to an end.
    #[must_use]
    pub fn of(outcome: Option<&Result<(), String>>) -> FlightOutcome {
        match outcome {
            Some(Ok(())) => FlightOutcome::Completed,
            Some(Err(e)) => FlightOutcome::Failed(e.clone()),
            None => FlightOutcome::Unknown,
        }
    }

    #[must_use]
    pub fn completed(&self) -> bool {
        *self == FlightOutcome::Completed
    }
}

impl std::fmt::Display for FlightOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            FlightOutcome::Completed => "completed",
            FlightOutcome::Crashed => "crashed",
            FlightOutcome::Failed(why) => why,
            FlightOutcome::Unknown => "unknown",
        })
    }
}

impl Serialize for FlightOutcome {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serialised_as_the_strings_the_records_always_had() {
        let json = |o: &FlightOutcome| serde_json::to_string(o).expect("json");
        assert_eq!(json(&FlightOutcome::Completed), "\"completed\"");
        assert_eq!(json(&FlightOutcome::Crashed), "\"crashed\"");
        assert_eq!(json(&FlightOutcome::Unknown), "\"unknown\"");
        assert_eq!(
            json(&FlightOutcome::Failed("crash: touchdown".into())),
            "\"crash: touchdown\""
        );
        assert!(FlightOutcome::of(Some(&Ok(()))).completed());
        assert!(!FlightOutcome::of(Some(&Err("timeout".into()))).completed());
        assert_eq!(FlightOutcome::of(None), FlightOutcome::Unknown);
    }
}
