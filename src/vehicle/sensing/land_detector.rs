//! The land detector: on the ground at home height and (nearly) still, and, while armed, not
//! pushing off (thrust below 1.05 × hover) unless it has not yet taken off.

/// Inputs of one detection.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct LandInput {
    pub alt_m: f64,
    pub speed_mps: f64,
    pub armed: bool,
    pub took_off: bool,
    pub thrust_n: f64,
    pub hover_thrust_n: f64,
}

/// Below this height above home the vehicle may be landed.
pub const LANDED_ALT_M: f64 = 0.3;
/// Slower than this it may be landed.
pub const LANDED_SPEED_MPS: f64 = 0.5;

/// Whether the vehicle is landed.
#[must_use]
pub fn landed(i: &LandInput) -> bool {
    i.alt_m < LANDED_ALT_M
        && i.speed_mps < LANDED_SPEED_MPS
        && (!i.armed || i.thrust_n < 1.05 * i.hover_thrust_n || !i.took_off)
}

#[cfg(test)]
mod tests {
    use super::*;

    const REST: LandInput = LandInput {
        alt_m: 0.0,
        speed_mps: 0.0,
        armed: false,
        took_off: false,
        thrust_n: 0.0,
        hover_thrust_n: 357.8,
    };

    #[test]
    fn landed_cases() {
        assert!(landed(&REST));
        assert!(!landed(&LandInput { alt_m: 0.5, ..REST }), "too high");
        assert!(
            !landed(&LandInput {
                speed_mps: 1.0,
                ..REST
            }),
            "moving"
        );
        // Armed after a flight and pushing hard: lifting off, not landed.
        let pushing = LandInput {
            armed: true,
            took_off: true,
            thrust_n: 400.0,
            ..REST
        };
        assert!(!landed(&pushing));
        assert!(landed(&LandInput {
            thrust_n: 300.0,
            ..pushing
        }));
        assert!(
            landed(&LandInput {
                took_off: false,
                ..pushing
            }),
            "before the take-off"
        );
    }
}
