//! The simulated battery, in sim time (PX4 SITL simulates its battery in the autopilot too; its
//! `battery_simulator` drains at a fixed rate, this one by what the rotors are asked for).
//! With a motor efficiency (`SIM_BAT_MOT_EFF`, set from the vehicle file's `rotors.efficiency`)
//! each rotor draws its shaft power, reaction torque × speed = `ROT_B` ω³, over that efficiency,
//! at the speed commanded. Without one (0: a vehicle whose k and b are not a real propeller's,
//! as the paper's) the power at hover is `SIM_BAT_HOVER_W`, and away from hover it scales as
//! thrust^1.5 (momentum theory: induced power of a rotor is T^1.5 / sqrt(2 ρ A)). Disarmed it
//! draws nothing. The
//! pack: `BAT1_N_CELLS` cells between `BAT1_V_EMPTY` and `BAT1_V_CHARGED` (open-circuit
//! voltage linear in the charge, as PX4's voltage-based estimate assumes), `BAT1_CAPACITY`.
//! The level against `BAT_LOW_THR` / `BAT_CRIT_THR` / `BAT_EMERGEN_THR` is what the failsafe
//! (`COM_LOW_BAT_ACT`) and the pre-arm check read.

/// The pack's parameters.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct BatteryParams {
    pub cells: u8,
    pub v_empty: f64,
    pub v_charged: f64,
    pub capacity_mah: f64,
    pub hover_w: f64,
    /// `ROT_B`: reaction torque per rotor speed squared, N m / (rad/s)².
    pub rotor_b: f64,
    /// Motor and ESC efficiency (0: the thrust^1.5 law with `hover_w`).
    pub motor_efficiency: f64,
    pub low: f64,
    pub critical: f64,
    pub emergency: f64,
}

/// How low the charge is (MAV_BATTERY_CHARGE_STATE's order).
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, PartialOrd, Ord)]
pub enum BatteryLevel {
    #[default]
    Ok,
    Low,
    Critical,
    Emergency,
}

/// The pack's state, and what telemetry shows of it.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Battery {
    /// Charge left, 0-1.
    pub remaining: f64,
    pub voltage_v: f64,
    pub current_a: f64,
    pub consumed_mah: f64,
    pub consumed_j: f64,
    pub cells: u8,
    pub level: BatteryLevel,
}

impl Battery {
    /// A pack charged to `remaining` (0-1).
    #[must_use]
    pub fn new(p: &BatteryParams, remaining: f64) -> Battery {
        let mut b = Battery {
            remaining: 0.0,
            voltage_v: 0.0,
            current_a: 0.0,
            consumed_mah: 0.0,
            consumed_j: 0.0,
            cells: p.cells,
            level: BatteryLevel::Ok,
        };
        b.recharge(p, remaining);
        b
    }

    /// The pack's charge set to `remaining` (0-1) under (maybe new) parameters; what was
    /// consumed so far stays counted.
    pub fn recharge(&mut self, p: &BatteryParams, remaining: f64) {
        self.remaining = remaining.clamp(0.0, 1.0);
        self.voltage_v = voltage(p, self.remaining);
        self.cells = p.cells;
        self.level = level(p, self.remaining);
    }

    /// `dt_s` of flight drawing `power_w` (see [`BatteryParams::power_w`]).
    pub fn drain(&mut self, p: &BatteryParams, power_w: f64, dt_s: f64) {
        let power_w = if power_w.is_finite() {
            power_w.max(0.0)
        } else {
            0.0
        };
        self.voltage_v = voltage(p, self.remaining);
        self.current_a = if self.voltage_v > 0.0 {
            power_w / self.voltage_v
        } else {
            0.0
        };
        let used_mah = self.current_a * dt_s.max(0.0) / 3.6;
        self.consumed_mah += used_mah;
        self.consumed_j += power_w * dt_s.max(0.0);
        if p.capacity_mah > 0.0 {
            self.remaining = (self.remaining - used_mah / p.capacity_mah).max(0.0);
        }
        self.level = level(p, self.remaining);
    }
}

impl BatteryParams {
    /// Electrical power drawn with the rotors at `rotor_speeds_radps` (commanded) giving
    /// `thrust_n` of `hover_thrust_n`, W; 0 when disarmed (the caller passes no rotors).
    #[must_use]
    pub fn power_w(
        &self,
        rotor_speeds_radps: &[f64; 4],
        thrust_n: f64,
        hover_thrust_n: f64,
    ) -> f64 {
        if self.motor_efficiency > 0.0 {
            let shaft: f64 = rotor_speeds_radps
                .iter()
                .filter(|w| w.is_finite())
                .map(|w| self.rotor_b * w.abs().powi(3))
                .sum();
            // (A floor: an efficiency of 1e-300 would make the power infinite, which drains
            // nothing.)
            return shaft / self.motor_efficiency.max(0.01);
        }
        let ratio = if hover_thrust_n > 0.0 && thrust_n.is_finite() {
            (thrust_n / hover_thrust_n).clamp(0.0, 10.0)
        } else {
            0.0
        };
        self.hover_w * ratio.powf(1.5)
    }
}

fn voltage(p: &BatteryParams, remaining: f64) -> f64 {
    f64::from(p.cells) * (p.v_empty + remaining * (p.v_charged - p.v_empty))
}

fn level(p: &BatteryParams, remaining: f64) -> BatteryLevel {
    if remaining <= p.emergency {
        BatteryLevel::Emergency
    } else if remaining <= p.critical {
        BatteryLevel::Critical
    } else if remaining <= p.low {
        BatteryLevel::Low
    } else {
        BatteryLevel::Ok
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn pack() -> BatteryParams {
        BatteryParams {
            cells: 12,
            v_empty: 3.5,
            v_charged: 4.2,
            capacity_mah: 44_000.0,
            hover_w: 5000.0,
            rotor_b: 3.050e-5,
            motor_efficiency: 0.0,
            low: 0.15,
            critical: 0.07,
            emergency: 0.05,
        }
    }

    #[test]
    fn energy_balance_at_hover() {
        // Independent: with V(q) = N (v_e + q Δ) and dq/dt = -P / (C V(q)), separating
        // variables gives N (v_e q + Δ q²/2) from q1 to 1 = P t / C, a quadratic in q1.
        let p = pack();
        let mut b = Battery::new(&p, 1.0);
        assert!((b.voltage_v - 50.4).abs() < 1e-9);
        let t_s = 600.0;
        for _ in 0..150_000 {
            b.drain(&p, p.power_w(&[0.0; 4], 357.8, 357.8), 0.004);
        }
        let (n, ve, dv) = (12.0, p.v_empty, p.v_charged - p.v_empty);
        let c_as = p.capacity_mah * 3.6;
        let f1 = n * (ve + dv / 2.0);
        let k = f1 - p.hover_w * t_s / c_as;
        let q1 = (-n * ve + ((n * ve).powi(2) + 2.0 * n * dv * k).sqrt()) / (n * dv);
        assert!((b.remaining - q1).abs() < 1e-5, "{} vs {q1}", b.remaining);
        assert!(
            (b.consumed_j - p.hover_w * t_s).abs() < 1e-2,
            "{}",
            b.consumed_j
        );
        assert!((b.remaining - (1.0 - b.consumed_mah / p.capacity_mah)).abs() < 1e-9);
        // Twice the thrust: 2^1.5 the power.
        let mut c = Battery::new(&p, 1.0);
        c.drain(&p, p.power_w(&[0.0; 4], 2.0 * 357.8, 357.8), 1.0);
        assert!((c.consumed_j - 5000.0 * 2f64.powf(1.5)).abs() < 1e-6);
    }

    #[test]
    fn the_rotors_draw_torque_times_speed_over_the_efficiency() {
        let p = BatteryParams {
            motor_efficiency: 0.84,
            ..pack()
        };
        // The default vehicle hovering (sitl/vehicles/paper.toml): 318.39 rad/s a rotor, where
        // the reaction torque is b w^2 = 3.092 N m; shaft power = torque x speed.
        let w = 318.39;
        let torque_nm = 3.050e-5 * w * w;
        let hover = p.power_w(&[w; 4], 0.0, 357.8);
        assert!((hover - 4.0 * torque_nm * w / 0.84).abs() < 1e-9, "{hover}");
        // T-Motor's table at 9,074 gf (a rotor's share of 36.47 kg is 9,118 gf): 1,157 W.
        assert!(
            (4550.0..4800.0).contains(&hover),
            "{hover} W: the file's 4.7 kW"
        );
        // Fixed k: thrust ~ w^2, so power ~ thrust^1.5, the law used without a motor model.
        let double = p.power_w(&[w * 2f64.sqrt(); 4], 0.0, 357.8);
        assert!((double / hover - 2f64.powf(1.5)).abs() < 1e-9);
        // A stopped rotor (a motor failure) draws nothing; a nonsense speed is not drawn.
        let three = p.power_w(&[w, w, w, 0.0], 0.0, 357.8);
        assert!((three - 0.75 * hover).abs() < 1e-9);
        assert_eq!(p.power_w(&[f64::NAN; 4], 0.0, 357.8), 0.0);
        let mut b = Battery::new(&p, 1.0);
        b.drain(&p, hover, 1.0);
        assert!((b.consumed_j - hover).abs() < 1e-9 && (b.current_a - hover / 50.4).abs() < 1e-9);
    }

    #[test]
    fn levels_follow_the_thresholds() {
        let p = pack();
        assert_eq!(Battery::new(&p, 0.5).level, BatteryLevel::Ok);
        assert_eq!(Battery::new(&p, 0.15).level, BatteryLevel::Low);
        assert_eq!(Battery::new(&p, 0.06).level, BatteryLevel::Critical);
        assert_eq!(Battery::new(&p, 0.01).level, BatteryLevel::Emergency);
        let mut b = Battery::new(&p, 1.0);
        b.drain(&p, p.power_w(&[0.0; 4], 0.0, 357.8), 1000.0);
        assert_eq!((b.remaining, b.current_a), (1.0, 0.0), "disarmed: no drain");
    }

    proptest! {
        #[test]
        fn charge_never_rises_and_stays_in_range(
            steps in proptest::collection::vec((any::<f64>(), -1.0f64..10.0), 1..50),
            motor_efficiency in prop_oneof![Just(0.0), 0.0f64..=1.0],
        ) {
            // Either power law, any speeds and thrusts (NaN, infinite, negative) and steps.
            let p = BatteryParams { motor_efficiency, ..pack() };
            let mut b = Battery::new(&p, 0.3);
            for (thrust, dt) in steps {
                let before = b.remaining;
                b.drain(&p, p.power_w(&[thrust; 4], thrust, 357.8), dt);
                prop_assert!(b.remaining <= before && (0.0..=1.0).contains(&b.remaining));
                prop_assert!(b.voltage_v.is_finite() && b.current_a.is_finite());
            }
        }
    }
}
