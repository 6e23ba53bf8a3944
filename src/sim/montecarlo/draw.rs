//! One run's draw of the uncertain inputs, from a generator seeded by `(seed, run)` alone,
//! in a fixed order, and the vehicle it makes.

use serde::Serialize;
use sitl::Vehicle;
use sitl::noise::Gaussian;

use crate::control::release::point_inertia;

use super::study::{Dist, Uncertainty};

/// The run's generator seed: SplitMix64's finaliser over the study seed and the run index, so
/// neighbouring runs and neighbouring seeds are unrelated streams.
#[must_use]
pub fn run_seed(seed: u64, run: usize) -> u64 {
    let mix = |mut z: u64| {
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    };
    mix(mix(seed.wrapping_add(0x9E37_79B9_7F4A_7C15))
        ^ (run as u64).wrapping_mul(0xD1B5_4A32_D192_ED03))
}

/// What one run drew. Offsets from the vehicle file's values, except the wind's.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Draw {
    pub seed: u64,
    /// Per station (the vehicle file's order, at most 2 drawn; more stay nominal).
    pub payload_mass_kg: [f64; 2],
    pub payload_position_m: [[f64; 3]; 2],
    pub airframe_mass_kg: f64,
    pub airframe_cg_m: [f64; 3],
    pub inertia_fraction: [f64; 3],
    pub wind_speed_mps: f64,
    /// Direction the wind blows towards, from north, clockwise.
    pub wind_towards_deg: f64,
    pub gust_intensity_mps: f64,
    pub turbulence_w20_mps: f64,
    /// Per release of the scenario (at most 2 drawn).
    pub release_jitter_s: [f64; 2],
    /// The sensor and wind noise seed, if drawn.
    pub noise_seed: Option<u64>,
    /// Parameter offsets, by name (sorted).
    pub params: Vec<(String, f64)>,
}

impl Draw {
    /// Run `run`'s draw, in a fixed order (payload masses, payload positions, airframe mass,
    /// CG, inertia, wind speed and direction, gust, turbulence, release jitters, noise seed,
    /// parameters by name): reproducible from the study file, its seed and the run.
    #[must_use]
    pub fn new(u: &Uncertainty, seed: u64, run: usize, releases: usize) -> Draw {
        let s = run_seed(seed, run);
        let mut g = Gaussian::new(s);
        let g3 = |dist: &Dist, g: &mut Gaussian| [0; 3].map(|_| dist.draw(g));
        let payload_mass_kg = [0; 2].map(|_| u.payload_mass_kg.draw(&mut g));
        let payload_position_m = [0; 2].map(|_| g3(&u.payload_position_m, &mut g));
        let airframe_mass_kg = u.airframe_mass_kg.draw(&mut g);
        let airframe_cg_m = g3(&u.airframe_cg_m, &mut g);
        let inertia_fraction = g3(&u.inertia_fraction, &mut g);
        let wind_speed_mps = u.wind_speed_mps.draw(&mut g).max(0.0);
        let wind_towards_deg = 360.0 * g.unit();
        let gust_intensity_mps = u.gust_intensity_mps.draw(&mut g).max(0.0);
        let turbulence_w20_mps = u.turbulence_w20_mps.draw(&mut g).clamp(0.0, 50.0);
        let mut release_jitter_s = [0.0; 2];
        for j in release_jitter_s.iter_mut().take(releases) {
            *j = u.release_jitter_s.draw(&mut g);
        }
        let noise = (g.unit() * (1u64 << 53) as f64) as u64;
        let params = u
            .params
            .iter()
            .map(|(n, dist)| (n.clone(), dist.draw(&mut g)))
            .collect();
        Draw {
            seed: s,
            payload_mass_kg,
            payload_position_m,
            airframe_mass_kg,
            airframe_cg_m,
            inertia_fraction,
            wind_speed_mps,
            wind_towards_deg,
            gust_intensity_mps,
            turbulence_w20_mps,
            release_jitter_s,
            noise_seed: u.sensor_seed.then_some(noise),
            params,
        }
    }

    fn airframe_changes(&self) -> bool {
        self.airframe_mass_kg != 0.0
            || self.airframe_cg_m != [0.0; 3]
            || self.inertia_fraction != [0.0; 3]
    }

    /// The airframe section (`mass_kg`, `cg_m`, `inertia_ref_kgm2` about the reference point)
    /// as the drawn body: its inertia about its own CG, `I_cg = I_ref − m (|c|² E − c cᵀ)`,
    /// has each axis's mass spread scaled by 1 + `inertia_fraction` (the second moments
    /// `S = tr(I)/2 E − I`, diagonal scaled, `I = tr(S) E − S`) and grows with the mass; the
    /// body then sits at the drawn CG and is moved back to the reference point. So a drawn
    /// airframe is a physical body however flat the nominal one is (the paper's has
    /// Ixx + Iyy within 0.3 % of Izz: scaling its moments, or moving its CG with the tensor
    /// about the reference point held, breaks the triangle inequalities).
    fn airframe(&self, a: &mut toml::Table) {
        let num = |v: &toml::Value| v.as_float().or(v.as_integer().map(|x| x as f64));
        let vec3 = |v: Option<&toml::Value>| -> Option<nalgebra::Vector3<f64>> {
            let r = v?.as_array()?;
            Some(nalgebra::Vector3::new(
                num(r.first()?)?,
                num(r.get(1)?)?,
                num(r.get(2)?)?,
            ))
        };
        let Some(m) = a.get("mass_kg").and_then(num) else {
            return;
        };
        let (Some(c), Some(rows)) = (
            vec3(a.get("cg_m")),
            a.get("inertia_ref_kgm2").and_then(|r| r.as_array()),
        ) else {
            return;
        };
        let rows: Vec<Option<nalgebra::Vector3<f64>>> =
            rows.iter().map(|r| vec3(Some(r))).collect();
        let [Some(r0), Some(r1), Some(r2)] = rows[..] else {
            return;
        };
        let id = nalgebra::Matrix3::identity();
        let i_cg = nalgebra::Matrix3::from_rows(&[r0.transpose(), r1.transpose(), r2.transpose()])
            - point_inertia(m, &c);
        let mut spread = id * (0.5 * i_cg.trace()) - i_cg;
        for i in 0..3 {
            spread[(i, i)] *= (1.0 + self.inertia_fraction[i]).max(0.0);
        }
        let m2 = (m + self.airframe_mass_kg).max(0.01 * m);
        let c2 = c + nalgebra::Vector3::from(self.airframe_cg_m);
        let i_cg2 = (id * spread.trace() - spread) * (m2 / m);
        let i_ref = i_cg2 + point_inertia(m2, &c2);
        let f = toml::Value::Float;
        a.insert("mass_kg".into(), f(m2));
        a.insert(
            "cg_m".into(),
            toml::Value::Array(c2.iter().map(|x| f(*x)).collect()),
        );
        a.insert(
            "inertia_ref_kgm2".into(),
            toml::Value::Array(
                (0..3)
                    .map(|i| toml::Value::Array((0..3).map(|j| f(i_ref[(i, j)])).collect()))
                    .collect(),
            ),
        );
    }

    /// The vehicle file `text` with the draw applied, validated as any vehicle file. A
    /// tabulated vehicle (Table 1's masses as printed) has no airframe or payload masses to
    /// vary: those draws leave it as it is (the summary says so).
    pub fn vehicle(&self, text: &str, file: &str) -> Result<Vehicle, String> {
        let mut t: toml::Table = toml::from_str(text).map_err(|e| format!("{file}: {e}"))?;
        let add = |v: &mut toml::Value, dx: f64| {
            if let Some(x) = v.as_float().or(v.as_integer().map(|i| i as f64)) {
                *v = toml::Value::Float(x + dx);
            }
        };
        if let Some(a) = t.get_mut("airframe").and_then(|a| a.as_table_mut())
            && self.airframe_changes()
        {
            self.airframe(a);
        }
        if let Some(stations) = t.get_mut("station").and_then(|s| s.as_array_mut()) {
            for (i, s) in stations.iter_mut().enumerate().take(2) {
                let Some(s) = s.as_table_mut() else { continue };
                if let Some(m) = s.get_mut("mass_kg") {
                    add(m, self.payload_mass_kg[i]);
                }
                if let Some(p) = s.get_mut("position_m").and_then(|p| p.as_array_mut()) {
                    for (c, d) in p.iter_mut().zip(self.payload_position_m[i]) {
                        add(c, d);
                    }
                }
            }
        }
        let text = toml::to_string(&t).map_err(|e| format!("{file}: {e}"))?;
        let mut v = Vehicle::from_toml(&text, file).map_err(|e| format!("drawn vehicle: {e}"))?;
        let (s, c) = self.wind_towards_deg.to_radians().sin_cos();
        v.wind.velocity_ned_mps += nalgebra::Vector3::new(c, s, 0.0) * self.wind_speed_mps;
        v.wind.gust_intensity_mps += self.gust_intensity_mps;
        v.wind.turbulence_w20_mps += self.turbulence_w20_mps;
        if let Some(n) = self.noise_seed {
            v.wind.seed = n;
            v.sensors.seed = n ^ 0x5EED;
        }
        Ok(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PAPER: &str = include_str!("../../../sitl/vehicles/paper.toml");

    #[test]
    fn a_run_draws_the_same_whoever_asks_and_runs_differ() {
        let u = Uncertainty::default();
        assert_eq!(Draw::new(&u, 7, 3, 2), Draw::new(&u, 7, 3, 2));
        assert_ne!(Draw::new(&u, 7, 3, 2), Draw::new(&u, 7, 4, 2));
        assert_ne!(Draw::new(&u, 8, 3, 2), Draw::new(&u, 7, 3, 2));
        assert_ne!(run_seed(0, 0), run_seed(0, 1));
    }

    #[test]
    fn the_drawn_vehicle_carries_the_draw() {
        let u = Uncertainty::default();
        let d = Draw::new(&u, 1, 0, 2);
        let nominal = Vehicle::from_toml(PAPER, "paper.toml").expect("valid");
        let v = d.vehicle(PAPER, "paper.toml").expect("valid draw");
        let all = |v: &Vehicle| *v.mass_properties(v.all_stations());
        let dm = all(&v).mass_kg - all(&nominal).mass_kg;
        let want = d.airframe_mass_kg + d.payload_mass_kg[0] + d.payload_mass_kg[1];
        assert!((dm - want).abs() < 1e-9, "{dm} vs {want}");
        assert!((v.wind.velocity_ned_mps.xy().norm() - d.wind_speed_mps).abs() < 1e-9);
        assert_eq!(v.sensors.seed, d.noise_seed.expect("drawn") ^ 0x5EED);
        // Nothing drawn: the vehicle file's vehicle.
        let none = Uncertainty {
            payload_mass_kg: Dist::None,
            payload_position_m: Dist::None,
            airframe_mass_kg: Dist::None,
            airframe_cg_m: Dist::None,
            inertia_fraction: Dist::None,
            wind_speed_mps: Dist::None,
            gust_intensity_mps: Dist::None,
            turbulence_w20_mps: Dist::None,
            release_jitter_s: Dist::None,
            sensor_seed: false,
            params: Default::default(),
        };
        let v = Draw::new(&none, 1, 0, 2)
            .vehicle(PAPER, "paper.toml")
            .expect("valid");
        assert_eq!(all(&v), all(&nominal));
        assert_eq!(v.wind, nominal.wind);
    }

    #[test]
    fn every_draw_is_a_physical_vehicle_and_a_moved_cg_keeps_the_body() {
        // Three times the default spreads: still a valid vehicle every run.
        let u = Uncertainty {
            airframe_cg_m: Dist::Normal {
                mean: 0.0,
                sd: 0.015,
            },
            inertia_fraction: Dist::Uniform {
                min: -0.15,
                max: 0.15,
            },
            ..Uncertainty::default()
        };
        for run in 0..300 {
            let d = Draw::new(&u, 9, run, 2);
            assert!(
                d.vehicle(PAPER, "paper.toml").is_ok(),
                "run {run}: {:?}",
                d.vehicle(PAPER, "paper.toml").err()
            );
        }
        // Only the airframe's CG drawn: the whole vehicle's inertia about the reference point
        // changes, the airframe's about its own CG does not.
        let mut only_cg = Draw::new(&u, 9, 0, 2);
        only_cg.payload_mass_kg = [0.0; 2];
        only_cg.payload_position_m = [[0.0; 3]; 2];
        only_cg.airframe_mass_kg = 0.0;
        only_cg.inertia_fraction = [0.0; 3];
        only_cg.airframe_cg_m = [0.01, -0.02, 0.005];
        let v = only_cg.vehicle(PAPER, "paper.toml").expect("valid");
        let n = Vehicle::from_toml(PAPER, "paper.toml").expect("valid");
        let bare = |v: &Vehicle| *v.mass_properties(sitl::StationSet::EMPTY);
        let (a, b) = (bare(&v), bare(&n));
        assert!((a.cg_m - b.cg_m - nalgebra::Vector3::new(0.01, -0.02, 0.005)).norm() < 1e-12);
        assert!(
            (a.inertia_cg_kgm2 - b.inertia_cg_kgm2).norm() < 1e-9,
            "{} vs {}",
            a.inertia_cg_kgm2,
            b.inertia_cg_kgm2
        );
    }
}
