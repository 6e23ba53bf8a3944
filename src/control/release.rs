//! Release feed-forward: the autopilot commands a release, so it knows the instant and (from
//! the station parameters `PLD_<n>_MASS`, `PLD_<n>_POS_*`) what leaves. At the commanded
//! release the controller's belief of the vehicle's mass properties ([`MassModel`]) jumps to
//! the post-release one: the hover thrust (mass) estimate drops by the payload's mass, the CG
//! offset moves to the new CG and the rate loop's inertia becomes the new one about it. The
//! CG offset gives the attitude loop the moment the thrust now makes about the new CG as a
//! feed-forward torque, `τ = c × (0, 0, −T)` about the reference point the mixer works about.
//!
//! The estimators carry on from there, so a wrong parameter is corrected, not trusted: the
//! hover thrust estimator measures the mass, and the cascade's CG-offset estimator moves the
//! roll and pitch torque its rate integrals hold into the offset (`PLD_FF_CG_TAU`).
//!
//! A release that does not happen (the servo moved, the payload stuck) leaves the vehicle as
//! heavy as before: `PLD_FF_CHK_T` after the command the mass estimate is compared with the
//! jump, and if less than half the payload's mass has gone the release is reported as not
//! made and the CG and inertia jump is taken back ([`ReleaseVerdict`]).
//!
//! The model is read once from the parameters ([`ReleaseModel`]): the take-off vehicle
//! (`VEH_*`), its two stations (`PLD_RIGHT_OUT`/`PLD_LEFT_OUT`, `PLD_<n>_MASS`,
//! `PLD_<n>_POS_*`) and the PWM that releases (`PLD_REL_PWM`, [`ReleaseThreshold`], the
//! vehicle file's `payload.release_pwm_us` that the plant releases at). Whatever needs the
//! vehicle's mass properties after a set of releases (the controllers' jump, the release
//! check, the forward-flight trim, the transition's weight) asks it; [`MassModel::without`] is
//! the one piece of arithmetic.
//!
//! Pure: the model's arithmetic is the parallel-axis theorem, tested against the plant's own
//! mass properties (`tests/it/control_vs_plant.rs`).

use nalgebra::{Matrix3, Vector3};

use super::NominalVehicle;
use crate::params::{ParamError, Params};

/// A payload station as the autopilot knows it from its parameters.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct StationModel {
    /// The servo output that releases it (`PLD_RIGHT_OUT`, `PLD_LEFT_OUT`).
    pub output: u8,
    pub mass_kg: f64,
    /// The payload's CG, FRD, relative to the reference point.
    pub pos_frd_m: Vector3<f64>,
}

/// The PWM at or above which a station's servo output releases it (`PLD_REL_PWM`, µs): the
/// one threshold the plant and the autopilot share (`run` and `sim` set it from the vehicle
/// file's `payload.release_pwm_us`).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct ReleaseThreshold {
    pub pwm_us: u16,
}

impl ReleaseThreshold {
    /// The plant's default (a vehicle file without `payload.release_pwm_us`).
    pub const DEFAULT: ReleaseThreshold = ReleaseThreshold { pwm_us: 1700 };

    /// From `PLD_REL_PWM`.
    pub fn from_params(p: &Params) -> Result<ReleaseThreshold, ParamError> {
        // An integer parameter in 1000-2200 (Params::set checks).
        Ok(ReleaseThreshold {
            pwm_us: p.get("PLD_REL_PWM")? as u16,
        })
    }

    /// Whether a PWM on a station's output asks for its release.
    #[must_use]
    pub fn asks(self, pwm_us: Option<u16>) -> bool {
        pwm_us.is_some_and(|p| p >= self.pwm_us)
    }
}

/// What the autopilot knows of the vehicle's payloads, read once from the parameters: the
/// take-off vehicle, its stations and the PWM that releases them. The mass properties after
/// any set of releases come from here ([`ReleaseModel::after`]).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ReleaseModel {
    /// The take-off vehicle (`VEH_MASS`, `VEH_I*`), its CG at the reference point.
    pub nominal: MassModel,
    pub gravity_mps2: f64,
    /// Station 1 (`PLD_RIGHT_OUT`, `PLD_1_*`) and 2 (`PLD_LEFT_OUT`, `PLD_2_*`).
    pub stations: [StationModel; 2],
    pub threshold: ReleaseThreshold,
}

impl ReleaseModel {
    pub fn from_params(p: &Params) -> Result<ReleaseModel, ParamError> {
        let station = |n: u8, out: &str| -> Result<StationModel, ParamError> {
            let g = |k: &str| p.get(&format!("PLD_{n}_{k}"));
            Ok(StationModel {
                // An integer parameter in 1-16 (Params::set checks).
                output: p.get(out)? as u8,
                mass_kg: g("MASS")?,
                pos_frd_m: Vector3::new(g("POS_X")?, g("POS_Y")?, g("POS_Z")?),
            })
        };
        let nominal = NominalVehicle::from_params(p)?;
        Ok(ReleaseModel {
            nominal: MassModel::nominal(&nominal),
            gravity_mps2: nominal.gravity_mps2,
            stations: [station(1, "PLD_RIGHT_OUT")?, station(2, "PLD_LEFT_OUT")?],
            threshold: ReleaseThreshold::from_params(p)?,
        })
    }

    /// The servo outputs of stations 1 and 2.
    #[must_use]
    pub fn outputs(&self) -> [u8; 2] {
        [self.stations[0].output, self.stations[1].output]
    }

    /// The index of the station on servo output `output`.
    #[must_use]
    pub fn station_on(&self, output: u8) -> Option<usize> {
        self.stations.iter().position(|s| s.output == output)
    }

    /// The take-off vehicle without the stations in `gone` (bit i: station i + 1): each
    /// station's point mass taken out in turn ([`MassModel::without`]).
    #[must_use]
    pub fn after(&self, gone: u16) -> MassModel {
        self.stations
            .iter()
            .enumerate()
            .filter(|(i, _)| gone & (1 << i) != 0)
            .fold(self.nominal, |m, (_, s)| m.without(s.mass_kg, &s.pos_frd_m))
    }
}

/// The feed-forward's parameters.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ReleaseParams {
    /// The controller flying uses the feed-forward (`PLD_FF_EN` for the cascade, `PAP_REL_FF`
    /// for the paper's).
    pub enabled: bool,
    /// CG-offset estimator time constant, s (0: the offset only jumps).
    pub cg_tau_s: f64,
    /// Time after a release at which the mass estimate is checked, s.
    pub check_after_s: f64,
    /// The stations and what they weigh.
    pub model: ReleaseModel,
}

impl ReleaseParams {
    /// `paper`: whether the paper's controller flies (its switch is `PAP_REL_FF`).
    pub fn from_params(p: &Params, paper: bool) -> Result<ReleaseParams, ParamError> {
        let switch = if paper { "PAP_REL_FF" } else { "PLD_FF_EN" };
        Ok(ReleaseParams {
            enabled: p.get(switch)? == 1.0,
            cg_tau_s: p.get("PLD_FF_CG_TAU")?,
            check_after_s: p.get("PLD_FF_CHK_T")?,
            model: ReleaseModel::from_params(p)?,
        })
    }
}

/// What the controller believes about the vehicle's mass properties.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct MassModel {
    pub mass_kg: f64,
    /// CG, FRD, relative to the reference point.
    pub cg_frd_m: Vector3<f64>,
    /// Inertia about the CG, FRD.
    pub inertia_kgm2: Matrix3<f64>,
}

/// The inertia of a point mass `m` at `d` about the origin: `m (|d|² E − d dᵀ)`.
#[must_use]
pub fn point_inertia(m: f64, d: &Vector3<f64>) -> Matrix3<f64> {
    (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * m
}

impl MassModel {
    /// The take-off vehicle: the nominal mass and inertia, the CG at the reference point.
    #[must_use]
    pub fn nominal(n: &NominalVehicle) -> MassModel {
        MassModel {
            mass_kg: n.mass_kg,
            cg_frd_m: Vector3::zeros(),
            inertia_kgm2: n.inertia_kgm2,
        }
    }

    /// The vehicle without a point mass `mass_kg` at `pos_frd_m`: the remaining mass, its CG,
    /// and its inertia about that CG (parallel axes: the point's inertia about the old CG out,
    /// then the remainder moved from the old CG to the new). The payload's own inertia about
    /// its CG is neglected (on the paper's vehicle 0.07 kg m² of 10). A station heavier than
    /// the vehicle's tenth-last (nonsense parameters) leaves the model as it is.
    #[must_use]
    pub fn without(&self, mass_kg: f64, pos_frd_m: &Vector3<f64>) -> MassModel {
        let left_kg = self.mass_kg - mass_kg;
        if !(mass_kg > 0.0
            && left_kg >= 0.1 * self.mass_kg
            && pos_frd_m.iter().all(|x| x.is_finite()))
        {
            return *self;
        }
        let cg = (self.cg_frd_m * self.mass_kg - pos_frd_m * mass_kg) / left_kg;
        let inertia = self.inertia_kgm2
            - point_inertia(mass_kg, &(pos_frd_m - self.cg_frd_m))
            - point_inertia(left_kg, &(cg - self.cg_frd_m));
        // A body's inertia keeps a positive diagonal; if the parameters break that, the old
        // inertia is the better guess.
        let inertia = if (0..3).all(|i| inertia[(i, i)] > 0.0) {
            inertia
        } else {
            self.inertia_kgm2
        };
        MassModel {
            mass_kg: left_kg,
            cg_frd_m: cg,
            inertia_kgm2: inertia,
        }
    }
}

/// The torque about the reference point that the collective thrust `thrust_n` (along body −z)
/// makes about a CG at `cg_frd_m`, with the sign that cancels it: `c × (0, 0, −T)`. The mixer
/// puts its torque about the reference point, so this is what it must add for no moment about
/// the CG.
#[must_use]
pub fn cg_torque_frd_nm(cg_frd_m: &Vector3<f64>, thrust_n: f64) -> Vector3<f64> {
    cg_frd_m.cross(&Vector3::new(0.0, 0.0, -thrust_n))
}

/// What the check after a commanded release found.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum ReleaseVerdict {
    /// The mass estimate fell by at least half the payload's mass.
    Released { output: u8, mass_drop_kg: f64 },
    /// It did not: the payload is still on (the feed-forward is taken back).
    NotReleased {
        output: u8,
        mass_drop_kg: f64,
        expected_kg: f64,
    },
}

/// A commanded release awaiting its check.
#[derive(Copy, Clone, Debug, PartialEq)]
struct Pending {
    output: u8,
    /// Set at the first update after the command (the controller has no clock of its own).
    at_us: Option<u64>,
    before: MassModel,
    after: MassModel,
    expected_kg: f64,
}

/// The releases a controller has been told of.
#[derive(Clone, Debug, PartialEq)]
pub struct ReleaseTracker {
    pub params: ReleaseParams,
    done: [bool; 2],
    pending: Vec<Pending>,
    verdicts: Vec<ReleaseVerdict>,
}

/// What a controller with a mass model offers the tracker.
pub trait MassBelief {
    fn mass_model(&self) -> MassModel;
    fn set_mass_model(&mut self, m: &MassModel);
    /// Whether it measures its mass (a hover thrust estimator): only then can a release be
    /// checked.
    fn measures_mass(&self) -> bool;
}

impl ReleaseTracker {
    #[must_use]
    pub fn new(params: ReleaseParams) -> ReleaseTracker {
        ReleaseTracker {
            params,
            done: [false; 2],
            pending: Vec::new(),
            verdicts: Vec::new(),
        }
    }

    /// The outputs whose release has been fed forward.
    #[must_use]
    pub fn released_outputs(&self) -> Vec<u8> {
        self.params
            .model
            .stations
            .iter()
            .zip(self.done)
            .filter(|(_, d)| *d)
            .map(|(s, _)| s.output)
            .collect()
    }

    /// The release of the station on `output` was commanded: jump the controller's model.
    /// `check`: verify it later (false for a controller that only waits for the next flight).
    /// Returns whether a station was fed forward.
    pub fn commanded(&mut self, output: u8, c: &mut dyn MassBelief, check: bool) -> bool {
        let Some(i) = self.params.model.station_on(output) else {
            return false;
        };
        if !self.params.enabled || self.done[i] {
            return false;
        }
        self.done[i] = true;
        let s = self.params.model.stations[i];
        let before = c.mass_model();
        let after = before.without(s.mass_kg, &s.pos_frd_m);
        c.set_mass_model(&after);
        if check && c.measures_mass() {
            self.pending.push(Pending {
                output,
                at_us: None,
                before,
                after,
                expected_kg: before.mass_kg - after.mass_kg,
            });
        }
        true
    }

    /// At each control update: the checks that are due.
    pub fn update(&mut self, time_us: u64, c: &mut dyn MassBelief) {
        let after_us = (self.params.check_after_s * 1e6) as u64;
        let mut i = 0;
        while i < self.pending.len() {
            let p = &mut self.pending[i];
            let at = *p.at_us.get_or_insert(time_us);
            if time_us < at + after_us {
                i += 1;
                continue;
            }
            let p = self.pending.remove(i);
            let now = c.mass_model();
            let drop = p.before.mass_kg - now.mass_kg;
            if drop >= 0.5 * p.expected_kg {
                self.verdicts.push(ReleaseVerdict::Released {
                    output: p.output,
                    mass_drop_kg: drop,
                });
            } else {
                // Still on: the CG goes back by the jump (what the estimator has learnt since
                // stays), the inertia to the one before; the mass estimate is already right.
                c.set_mass_model(&MassModel {
                    mass_kg: now.mass_kg,
                    cg_frd_m: now.cg_frd_m - (p.after.cg_frd_m - p.before.cg_frd_m),
                    inertia_kgm2: p.before.inertia_kgm2,
                });
                if let Some(j) = self.params.model.station_on(p.output) {
                    self.done[j] = false;
                }
                self.verdicts.push(ReleaseVerdict::NotReleased {
                    output: p.output,
                    mass_drop_kg: drop,
                    expected_kg: p.expected_kg,
                });
            }
        }
    }

    /// The verdicts since the last call.
    pub fn take_verdicts(&mut self) -> Vec<ReleaseVerdict> {
        std::mem::take(&mut self.verdicts)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn paper_like() -> MassModel {
        MassModel {
            mass_kg: 36.47,
            cg_frd_m: Vector3::zeros(),
            inertia_kgm2: Matrix3::new(10.4292, 0.0, 0.057, 0.0, 1.434, 0.0, 0.057, 0.0, 11.8074),
        }
    }

    #[test]
    fn removing_a_point_mass_conserves_mass_moment_and_the_inertia_about_the_reference() {
        let m = paper_like();
        let r = Vector3::new(0.12, 0.72, -0.06);
        let after = m.without(2.0, &r);
        assert_relative_eq!(after.mass_kg, 34.47, epsilon = 1e-12);
        // First moments: what is left plus what went is what was.
        assert_relative_eq!(
            after.cg_frd_m * after.mass_kg + r * 2.0,
            m.cg_frd_m * m.mass_kg,
            epsilon = 1e-12
        );
        // About the reference point the inertias add (parallel axes from each CG).
        let about_ref = |mm: &MassModel| mm.inertia_kgm2 + point_inertia(mm.mass_kg, &mm.cg_frd_m);
        assert_relative_eq!(
            about_ref(&after) + point_inertia(2.0, &r),
            about_ref(&m),
            epsilon = 1e-9
        );
        // Putting it back gives the start again.
        let back = MassModel {
            mass_kg: after.mass_kg + 2.0,
            cg_frd_m: (after.cg_frd_m * after.mass_kg + r * 2.0) / (after.mass_kg + 2.0),
            inertia_kgm2: about_ref(&after) + point_inertia(2.0, &r),
        };
        assert_relative_eq!(back.inertia_kgm2, m.inertia_kgm2, epsilon = 1e-9);
    }

    #[test]
    fn the_cg_torque_holds_thrust_off_a_shifted_cg() {
        // CG 5 cm left (−y): the thrust T at the reference point rolls the vehicle left about
        // the CG unless the rotors add +0.05 T of roll torque.
        let t = cg_torque_frd_nm(&Vector3::new(0.0, -0.05, 0.01), 350.0);
        assert_relative_eq!(t, Vector3::new(17.5, 0.0, 0.0), epsilon = 1e-12);
        let t = cg_torque_frd_nm(&Vector3::new(0.02, 0.0, 0.0), 100.0);
        assert_relative_eq!(t, Vector3::new(0.0, 2.0, 0.0), epsilon = 1e-12);
    }

    #[test]
    fn nonsense_stations_leave_the_model_alone() {
        let m = paper_like();
        for (mass, pos) in [
            (0.0, Vector3::new(0.0, 1.0, 0.0)),
            (36.0, Vector3::new(0.0, 1.0, 0.0)),
            (1.0, Vector3::new(f64::NAN, 0.0, 0.0)),
        ] {
            assert_eq!(m.without(mass, &pos), m);
        }
    }

    struct Belief(MassModel, bool);
    impl MassBelief for Belief {
        fn mass_model(&self) -> MassModel {
            self.0
        }
        fn set_mass_model(&mut self, m: &MassModel) {
            self.0 = *m;
        }
        fn measures_mass(&self) -> bool {
            self.1
        }
    }

    fn tracker() -> ReleaseTracker {
        let s = |output, y| StationModel {
            output,
            mass_kg: 2.0,
            pos_frd_m: Vector3::new(0.1, y, 0.0),
        };
        ReleaseTracker::new(ReleaseParams {
            enabled: true,
            cg_tau_s: 5.0,
            check_after_s: 2.0,
            model: ReleaseModel {
                nominal: paper_like(),
                gravity_mps2: 9.81,
                stations: [s(9, 0.7), s(10, -0.7)],
                threshold: ReleaseThreshold::DEFAULT,
            },
        })
    }

    #[test]
    fn the_model_gives_the_vehicle_after_any_set_of_releases() {
        let model = tracker().params.model;
        assert_eq!(model.after(0), model.nominal);
        let one = model.after(0b01);
        let s = model.stations[0];
        assert_eq!(one, model.nominal.without(s.mass_kg, &s.pos_frd_m));
        // Both gone: the mass, the first moment and the inertia about the reference point
        // are the take-off vehicle's less both point masses, whichever went first.
        let both = model.after(0b11);
        let about_ref = |mm: &MassModel| mm.inertia_kgm2 + point_inertia(mm.mass_kg, &mm.cg_frd_m);
        let (a, b) = (model.stations[0], model.stations[1]);
        assert_relative_eq!(both.mass_kg, 32.47, epsilon = 1e-12);
        assert_relative_eq!(
            both.cg_frd_m * both.mass_kg,
            -(a.pos_frd_m * a.mass_kg + b.pos_frd_m * b.mass_kg),
            epsilon = 1e-12
        );
        assert_relative_eq!(
            about_ref(&both),
            about_ref(&model.nominal)
                - point_inertia(a.mass_kg, &a.pos_frd_m)
                - point_inertia(b.mass_kg, &b.pos_frd_m),
            epsilon = 1e-9
        );
        let other_way = model
            .nominal
            .without(b.mass_kg, &b.pos_frd_m)
            .without(a.mass_kg, &a.pos_frd_m);
        assert_relative_eq!(both.cg_frd_m, other_way.cg_frd_m, epsilon = 1e-12);
        assert_relative_eq!(both.inertia_kgm2, other_way.inertia_kgm2, epsilon = 1e-9);
        assert_eq!(model.station_on(10), Some(1));
        assert_eq!(model.station_on(11), None);
        assert_eq!(model.outputs(), [9, 10]);
    }

    #[test]
    fn the_threshold_parameter_decides_what_asks_for_a_release() {
        let mut p = Params::default();
        let t = ReleaseThreshold::from_params(&p).expect("default");
        assert_eq!(t, ReleaseThreshold::DEFAULT);
        assert!(!t.asks(None) && !t.asks(Some(1699)) && t.asks(Some(1700)));
        p.set("PLD_REL_PWM", 1600.0).expect("in range");
        let t = ReleaseModel::from_params(&p).expect("valid").threshold;
        assert!(t.asks(Some(1650)) && !t.asks(Some(1550)));
        assert!(p.set("PLD_REL_PWM", 999.0).is_err() && p.set("PLD_REL_PWM", 2201.0).is_err());
    }

    #[test]
    fn a_release_is_fed_forward_once_and_checked_on_the_mass() {
        let mut t = tracker();
        let mut b = Belief(paper_like(), true);
        assert!(!t.commanded(11, &mut b, true), "no station there");
        assert!(t.commanded(9, &mut b, true));
        assert!(!t.commanded(9, &mut b, true), "once");
        assert!(b.0.cg_frd_m.y < -0.03);
        t.update(1_000_000, &mut b);
        // The estimator agrees: released.
        t.update(2_999_999, &mut b);
        assert!(t.take_verdicts().is_empty(), "not yet due");
        t.update(3_000_000, &mut b);
        assert!(matches!(
            t.take_verdicts()[..],
            [ReleaseVerdict::Released { output: 9, .. }]
        ));
        assert_eq!(t.released_outputs(), vec![9]);
    }

    #[test]
    fn a_stuck_payload_is_reported_and_the_jump_taken_back() {
        let mut t = tracker();
        let mut b = Belief(paper_like(), true);
        assert!(t.commanded(10, &mut b, true));
        t.update(0, &mut b);
        // The hover thrust estimator has found the old mass again; the CG estimator has learnt
        // a little of the way back.
        b.0.mass_kg = 36.4;
        b.0.cg_frd_m *= 0.8;
        let learnt = b.0.cg_frd_m
            - paper_like()
                .without(2.0, &Vector3::new(0.1, -0.7, 0.0))
                .cg_frd_m;
        t.update(2_000_000, &mut b);
        let v = t.take_verdicts();
        assert!(
            matches!(v[..], [ReleaseVerdict::NotReleased { output: 10, expected_kg, .. }] if (expected_kg - 2.0).abs() < 1e-9),
            "{v:?}"
        );
        assert_relative_eq!(b.0.cg_frd_m, learnt, epsilon = 1e-12);
        assert_eq!(b.0.inertia_kgm2, paper_like().inertia_kgm2);
        assert!(
            t.released_outputs().is_empty(),
            "a later command feeds it forward again"
        );
        assert!(t.commanded(10, &mut b, true));
    }

    #[test]
    fn off_nothing_moves_and_without_a_mass_measurement_nothing_is_checked() {
        let mut t = tracker();
        t.params.enabled = false;
        let mut b = Belief(paper_like(), true);
        assert!(!t.commanded(9, &mut b, true));
        assert_eq!(b.0, paper_like());
        let mut t = tracker();
        let mut b = Belief(paper_like(), false);
        assert!(t.commanded(9, &mut b, true));
        t.update(0, &mut b);
        t.update(10_000_000, &mut b);
        assert!(t.take_verdicts().is_empty());
    }
}
