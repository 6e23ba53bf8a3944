//! Sim time: the only clock the vehicle core sees. The plant owns it (each HIL state carries
//! it), the core is handed it with every step; nothing in the core reads the wall clock.

use std::fmt;

/// The Unix time, µs, that sim time 0 stands for wherever a wall date is wanted (tlog stamps,
/// SYSTEM_TIME): 2026-01-01T00:00:00Z, a fixed date, so the same flight gives the same bytes.
pub const BOOT_UNIX_US: u64 = 1_767_225_600_000_000;

/// Microseconds since the plant started (HIL `time_usec`).
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct SimTime(u64);

impl SimTime {
    pub const ZERO: SimTime = SimTime(0);

    #[must_use]
    pub const fn from_us(us: u64) -> SimTime {
        SimTime(us)
    }

    #[must_use]
    pub const fn as_us(self) -> u64 {
        self.0
    }

    #[must_use]
    pub fn as_secs(self) -> f64 {
        self.0 as f64 * 1e-6
    }

    /// Milliseconds since boot, as MAVLink's `time_boot_ms` (wraps after 49 days).
    #[must_use]
    pub fn boot_ms(self) -> u32 {
        (self.0 / 1000) as u32
    }

    /// Seconds from `earlier` to `self` (0 if `earlier` is later: a clock reset).
    #[must_use]
    pub fn secs_since(self, earlier: SimTime) -> f64 {
        self.0.saturating_sub(earlier.0) as f64 * 1e-6
    }

    /// Microseconds from `earlier` to `self` (0 if `earlier` is later).
    #[must_use]
    pub fn us_since(self, earlier: SimTime) -> u64 {
        self.0.saturating_sub(earlier.0)
    }

    /// `self` plus `secs` seconds (negative and NaN count as 0).
    #[must_use]
    pub fn plus_secs(self, secs: f64) -> SimTime {
        SimTime(self.0.saturating_add((secs.max(0.0) * 1e6) as u64))
    }
}

impl fmt::Display for SimTime {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:.3} s", self.as_secs())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arithmetic_saturates_instead_of_wrapping() {
        let t = SimTime::from_us(2_500_000);
        assert_eq!(t.boot_ms(), 2500);
        assert_eq!(t.secs_since(SimTime::from_us(500_000)), 2.0);
        assert_eq!(SimTime::ZERO.secs_since(t), 0.0);
        assert_eq!(t.plus_secs(0.5).as_us(), 3_000_000);
        assert_eq!(t.plus_secs(f64::NAN), t);
        assert_eq!(t.plus_secs(-3.0), t);
        assert_eq!(SimTime::from_us(u64::MAX).plus_secs(1.0).as_us(), u64::MAX);
    }
}
