//! Which payloads went, as the ground tool knows it: from SERVO_OUTPUT_RAW (a station's output
//! reaching the vehicle's release threshold, `PLD_REL_PWM`) and from the plant's news the
//! vehicle passes on as STATUSTEXT ("payload right released (output 9)"). The text confirms
//! a release and gives its exact time and the plant's name for the station; a release whose
//! text was lost (a dropped datagram, a link that lost a chunk) is still a release, at the time
//! its servo output was first seen up (the stream's period late at most).

/// Within this long (vehicle time) a text and a servo output's move are the same release; the
/// servo stream runs at a few Hz, so its sample may come up to a period after the text.
const SAME_RELEASE_S: f64 = 1.0;

/// A station's output as the tool watches it.
#[derive(Clone, Debug, PartialEq)]
struct Watched {
    /// The station's name (the vehicle's payload parameters name outputs, not stations: the
    /// names are the default airframe's, "right" and "left"; a text's name replaces them).
    name: String,
    output: u8,
    /// The last PWM seen on it (0: not driven), `None` before the first sample.
    last_us: Option<u16>,
}

/// The station outputs watched in SERVO_OUTPUT_RAW, and the outputs seen reaching the
/// threshold.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ServoWatch {
    watched: Vec<Watched>,
    threshold_us: u16,
    /// (vehicle time, station name, output) of each output seen going up to the threshold.
    seen: Vec<(f64, String, u8)>,
}

impl ServoWatch {
    /// Watches `stations` (name, servo output 1-16) against `threshold_us`.
    #[must_use]
    pub fn new(stations: &[(String, u8)], threshold_us: u16) -> ServoWatch {
        ServoWatch {
            watched: stations
                .iter()
                .filter(|(_, o)| (1..=16).contains(o))
                .map(|(name, output)| Watched {
                    name: name.clone(),
                    output: *output,
                    last_us: None,
                })
                .collect(),
            threshold_us,
            seen: Vec::new(),
        }
    }

    /// A SERVO_OUTPUT_RAW's outputs 1-16 at vehicle time `t_s`.
    pub fn saw(&mut self, t_s: f64, pwm_us: &[u16; 16]) {
        for w in &mut self.watched {
            let now = pwm_us[usize::from(w.output - 1)];
            if now >= self.threshold_us && w.last_us.is_some_and(|l| l < self.threshold_us) {
                self.seen.push((t_s, w.name.clone(), w.output));
            }
            w.last_us = Some(now);
        }
    }

    /// Every release: the plant's `said` (time, station, output if the text says it), each
    /// once; and each output seen up that no text confirms, at the time it was seen.
    #[must_use]
    pub fn releases(&self, said: &[(f64, &str, Option<u8>)]) -> Vec<(f64, String)> {
        let mut out: Vec<(f64, String)> = said
            .iter()
            .map(|(t, s, _)| (*t, (*s).to_string()))
            .collect();
        for (t, name, output) in &self.seen {
            let confirmed = said.iter().any(|(ts, s, o)| {
                (ts - t).abs() <= SAME_RELEASE_S && (*o == Some(*output) || s == name)
            });
            if !confirmed {
                tracing::warn!(
                    "servo output {output} reached the release threshold at {t:.2} s with no text from the plant: counted as station {name}'s release"
                );
                out.push((*t, name.clone()));
            }
        }
        out.sort_by(|a, b| a.0.total_cmp(&b.0));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn pwm(o9: u16, o10: u16) -> [u16; 16] {
        let mut p = [0u16; 16];
        p[8] = o9;
        p[9] = o10;
        p
    }

    fn watch() -> ServoWatch {
        ServoWatch::new(&[("right".into(), 9), ("left".into(), 10)], 1700)
    }

    #[test]
    fn a_text_confirms_and_a_lost_text_loses_no_release() {
        let mut w = watch();
        // Not driven (0) until the release, as this vehicle's payload outputs are.
        w.saw(0.0, &pwm(0, 0));
        w.saw(160.2, &pwm(1900, 0));
        w.saw(200.1, &pwm(1900, 1900));
        assert_eq!(w.releases(&[]).len(), 2);
        // Both texts: their times, once each.
        let both = [(160.0, "right", Some(9)), (200.0, "left", Some(10))];
        assert_eq!(
            w.releases(&both),
            vec![(160.0, "right".to_string()), (200.0, "left".to_string())]
        );
        // The second text lost: the servo's time.
        assert_eq!(
            w.releases(&both[..1]),
            vec![(160.0, "right".to_string()), (200.1, "left".to_string())]
        );
        // A text of a station the tool names otherwise confirms by its output.
        let named = [(160.0, "starboard", Some(9)), (200.0, "port", Some(10))];
        assert_eq!(w.releases(&named).len(), 2);
    }

    #[test]
    fn below_the_threshold_or_already_up_at_the_start_is_no_release() {
        let mut w = watch();
        w.saw(0.0, &pwm(1650, 1900));
        w.saw(1.0, &pwm(1699, 1900));
        assert!(
            w.releases(&[]).is_empty(),
            "1699 is below; 10 was up before"
        );
        w.saw(2.0, &pwm(1700, 1100));
        w.saw(3.0, &pwm(1100, 1700));
        w.saw(4.0, &pwm(1800, 1100));
        // 9 up at 2 s and again at 4 s (grabbed and released again), 10 up at 3 s.
        let r: Vec<f64> = w.releases(&[]).iter().map(|r| r.0).collect();
        assert_eq!(r, vec![2.0, 3.0, 4.0]);
    }

    proptest! {
        /// Any stream of outputs: no panic, and every release found is of a watched station
        /// at a time the stream had.
        #[test]
        fn any_stream_is_sane(samples in prop::collection::vec(prop::array::uniform16(any::<u16>()), 0..50), thr in 1000u16..2200) {
            let mut w = ServoWatch::new(&[("right".into(), 9), ("left".into(), 10), ("bad".into(), 0), ("bad".into(), 40)], thr);
            for (i, s) in samples.iter().enumerate() {
                w.saw(i as f64, s);
            }
            for (t, name) in w.releases(&[]) {
                prop_assert!(name == "right" || name == "left");
                prop_assert!(t >= 0.0 && t < samples.len() as f64);
            }
        }
    }
}
