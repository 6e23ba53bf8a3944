//! The simulated battery, in sim time (PX4 SITL simulates its battery in the autopilot too; its
//! `battery_simulator` drains at a fixed rate, this one by the thrust asked for). Electrical
//! power at hover is `SIM_BAT_HOVER_W`; away from hover it scales as thrust^1.5 (momentum
//! theory: induced power of a rotor is T^1.5 / sqrt(2 ρ A)); disarmed it draws nothing. The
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

    /// `dt_s` of flight asking for `thrust_n` (0 when disarmed) of `hover_thrust_n`.
    pub fn drain(&mut self, p: &BatteryParams, thrust_n: f64, hover_thrust_n: f64, dt_s: f64) {
        let ratio = if hover_thrust_n > 0.0 && thrust_n.is_finite() {
            (thrust_n / hover_thrust_n).clamp(0.0, 10.0)
        } else {
            0.0
        };
        let power_w = p.hover_w * ratio.powf(1.5);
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
            b.drain(&p, 357.8, 357.8, 0.004);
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
        c.drain(&p, 2.0 * 357.8, 357.8, 1.0);
        assert!((c.consumed_j - 5000.0 * 2f64.powf(1.5)).abs() < 1e-6);
    }

    #[test]
    fn levels_follow_the_thresholds() {
        let p = pack();
        assert_eq!(Battery::new(&p, 0.5).level, BatteryLevel::Ok);
        assert_eq!(Battery::new(&p, 0.15).level, BatteryLevel::Low);
        assert_eq!(Battery::new(&p, 0.06).level, BatteryLevel::Critical);
        assert_eq!(Battery::new(&p, 0.01).level, BatteryLevel::Emergency);
        let mut b = Battery::new(&p, 1.0);
        b.drain(&p, 0.0, 357.8, 1000.0);
        assert_eq!((b.remaining, b.current_a), (1.0, 0.0), "disarmed: no drain");
    }

    proptest! {
        #[test]
        fn charge_never_rises_and_stays_in_range(
            steps in proptest::collection::vec((any::<f64>(), -1.0f64..10.0), 1..50),
        ) {
            let p = pack();
            let mut b = Battery::new(&p, 0.3);
            for (thrust, dt) in steps {
                let before = b.remaining;
                b.drain(&p, thrust, 357.8, dt);
                prop_assert!(b.remaining <= before && (0.0..=1.0).contains(&b.remaining));
                prop_assert!(b.voltage_v.is_finite() && b.current_a.is_finite());
            }
        }
    }
}
