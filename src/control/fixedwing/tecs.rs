//! TECS, the total energy control system (Lambregts; PX4's `TECS` shape): the pusher controls
//! the rate of the specific total energy `E = g h + V²/2`, the pitch its balance
//! `B = w_h g h − w_v V²/2`. Pure: `dt` passed in.

/// TECS gains and limits (`FW_T_*`, `FW_THR_*`, `FW_P_LIM_*`).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct TecsParams {
    pub climb_max_mps: f64,
    pub sink_max_mps: f64,
    /// The sink rate at minimum throttle, trim airspeed (what the glide gives).
    pub sink_min_mps: f64,
    pub alt_tc_s: f64,
    pub tas_tc_s: f64,
    pub thr_damp: f64,
    pub thr_integ: f64,
    pub pitch_damp: f64,
    pub pitch_integ: f64,
    /// 0: height only, 2: speed only, 1: both alike.
    pub spd_weight: f64,
    pub thr_trim: f64,
    pub thr_min: f64,
    pub thr_max: f64,
    pub pitch_min_rad: f64,
    pub pitch_max_rad: f64,
    /// The pitch at trim (FW_PSP_OFF): the cruise angle of attack.
    pub pitch_offset_rad: f64,
    pub gravity_mps2: f64,
}

/// One sample of what TECS needs.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct TecsInput {
    pub alt_m: f64,
    pub alt_sp_m: f64,
    /// Height rate (up), m/s.
    pub climb_mps: f64,
    pub tas_mps: f64,
    pub tas_sp_mps: f64,
    /// Rate of change of the airspeed (along-path acceleration), m/s².
    pub tas_rate_mps2: f64,
}

/// TECS's output.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct TecsOutput {
    pub throttle: f64,
    pub pitch_sp_rad: f64,
    pub climb_sp_mps: f64,
}

/// The two integrators.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Tecs {
    thr_integ: f64,
    pitch_integ: f64,
}

/// Largest speed-rate demand, m/s².
const ACCEL_MAX_MPS2: f64 = 2.0;

impl Tecs {
    /// Resets both integrators (a new control phase).
    pub fn reset(&mut self) {
        *self = Tecs::default();
    }

    pub fn update(&mut self, p: &TecsParams, i: &TecsInput, dt_s: f64) -> TecsOutput {
        let g = p.gravity_mps2;
        let v = i.tas_mps.max(3.0);
        let climb_sp =
            ((i.alt_sp_m - i.alt_m) / p.alt_tc_s).clamp(-p.sink_max_mps, p.climb_max_mps);
        let accel_sp =
            ((i.tas_sp_mps - i.tas_mps) / p.tas_tc_s).clamp(-ACCEL_MAX_MPS2, ACCEL_MAX_MPS2);
        // Total energy rate: the pusher's.
        let ste_sp = g * climb_sp + v * accel_sp;
        let ste = g * i.climb_mps + v * i.tas_rate_mps2;
        let (ste_max, ste_min) = (g * p.climb_max_mps, -g * p.sink_min_mps);
        let ff = if ste_sp >= 0.0 {
            p.thr_trim + ste_sp / ste_max * (p.thr_max - p.thr_trim)
        } else {
            p.thr_trim - ste_sp / ste_min * (p.thr_trim - p.thr_min)
        };
        let k = 1.0 / (ste_max - ste_min);
        let err = ste_sp - ste;
        let unclamped = ff + k * p.thr_damp * err + self.thr_integ;
        let throttle = unclamped.clamp(p.thr_min, p.thr_max);
        // Integrate only where it helps leave the limit.
        if (unclamped < p.thr_max || err < 0.0) && (unclamped > p.thr_min || err > 0.0) {
            self.thr_integ = (self.thr_integ + k * p.thr_integ * err * dt_s).clamp(-0.5, 0.5);
        }
        // Energy balance: the pitch.
        let (wv, wh) = (
            p.spd_weight.clamp(0.0, 2.0),
            2.0 - p.spd_weight.clamp(0.0, 2.0),
        );
        let seb_sp = wh * g * climb_sp - wv * v * accel_sp;
        let seb = wh * g * i.climb_mps - wv * v * i.tas_rate_mps2;
        let seb_err = seb_sp - seb;
        let per_rad = v * g;
        let unclamped =
            p.pitch_offset_rad + (seb_sp + p.pitch_damp * seb_err) / per_rad + self.pitch_integ;
        let pitch = unclamped.clamp(p.pitch_min_rad, p.pitch_max_rad);
        if (unclamped < p.pitch_max_rad || seb_err < 0.0)
            && (unclamped > p.pitch_min_rad || seb_err > 0.0)
        {
            self.pitch_integ =
                (self.pitch_integ + p.pitch_integ * seb_err / per_rad * dt_s).clamp(-0.3, 0.3);
        }
        TecsOutput {
            throttle,
            pitch_sp_rad: pitch,
            climb_sp_mps: climb_sp,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn params() -> TecsParams {
        TecsParams {
            climb_max_mps: 4.0,
            sink_max_mps: 5.0,
            sink_min_mps: 2.0,
            alt_tc_s: 5.0,
            tas_tc_s: 5.0,
            thr_damp: 0.5,
            thr_integ: 0.3,
            pitch_damp: 1.0,
            pitch_integ: 0.3,
            spd_weight: 1.0,
            thr_trim: 0.65,
            thr_min: 0.0,
            thr_max: 1.0,
            pitch_min_rad: -0.35,
            pitch_max_rad: 0.44,
            pitch_offset_rad: 0.07,
            gravity_mps2: 9.81,
        }
    }

    fn at(alt: f64, alt_sp: f64, tas: f64, tas_sp: f64) -> TecsInput {
        TecsInput {
            alt_m: alt,
            alt_sp_m: alt_sp,
            climb_mps: 0.0,
            tas_mps: tas,
            tas_sp_mps: tas_sp,
            tas_rate_mps2: 0.0,
        }
    }

    #[test]
    fn on_target_it_flies_trim() {
        let mut t = Tecs::default();
        let o = t.update(&params(), &at(100.0, 100.0, 24.0, 24.0), 0.01);
        assert!((o.throttle - 0.65).abs() < 1e-12);
        assert!((o.pitch_sp_rad - 0.07).abs() < 1e-12);
    }

    #[test]
    fn low_it_adds_energy_and_pitches_up_and_slow_it_adds_energy_and_pitches_down() {
        let p = params();
        let low = Tecs::default().update(&p, &at(90.0, 100.0, 24.0, 24.0), 0.01);
        assert!(low.throttle > 0.65 && low.pitch_sp_rad > 0.07);
        assert!((low.climb_sp_mps - 2.0).abs() < 1e-12);
        let slow = Tecs::default().update(&p, &at(100.0, 100.0, 20.0, 24.0), 0.01);
        assert!(slow.throttle > 0.65 && slow.pitch_sp_rad < 0.07);
        // Too high and too fast: the energy is too much both ways: throttle down.
        let both = Tecs::default().update(&p, &at(110.0, 100.0, 28.0, 24.0), 0.01);
        assert!(both.throttle < 0.65);
    }

    proptest::proptest! {
        #[test]
        fn outputs_stay_in_their_limits(alt in -1e3f64..1e3, sp in -1e3f64..1e3, tas in 0.0f64..80.0, climb in -30.0f64..30.0, acc in -20.0f64..20.0) {
            let p = params();
            let mut t = Tecs::default();
            for _ in 0..50 {
                let o = t.update(&p, &TecsInput { alt_m: alt, alt_sp_m: sp, climb_mps: climb, tas_mps: tas, tas_sp_mps: 24.0, tas_rate_mps2: acc }, 0.02);
                proptest::prop_assert!((0.0..=1.0).contains(&o.throttle));
                proptest::prop_assert!(o.pitch_sp_rad >= p.pitch_min_rad && o.pitch_sp_rad <= p.pitch_max_rad);
            }
        }
    }
}
