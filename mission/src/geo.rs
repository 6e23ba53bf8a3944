//! Geodetic ↔ local NED on a tangent plane at home (WGS84 radii of curvature at home's
//! latitude). Accurate to centimetres within a few kilometres of home, which is what SITL
//! flights need.

use nalgebra::Vector3;

/// A geodetic position: degrees and metres above mean sea level.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Geo {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
}

/// PX4 SITL's default home (Zürich), which MAVSDK's examples expect.
pub const DEFAULT_HOME: Geo = Geo {
    lat_deg: 47.397742,
    lon_deg: 8.545594,
    alt_m: 488.0,
};

const A: f64 = 6_378_137.0;
const E2: f64 = 6.694_379_990_14e-3;

fn radii(lat_deg: f64) -> (f64, f64) {
    let s = lat_deg.to_radians().sin();
    let w = (1.0 - E2 * s * s).sqrt();
    // Meridian and prime-vertical radii.
    (A * (1.0 - E2) / (w * w * w), A / w)
}

impl Geo {
    /// The point `ned_m` from this one.
    #[must_use]
    pub fn offset(&self, ned_m: &Vector3<f64>) -> Geo {
        let (rm, rn) = radii(self.lat_deg);
        Geo {
            lat_deg: self.lat_deg + (ned_m.x / rm).to_degrees(),
            lon_deg: self.lon_deg + (ned_m.y / (rn * self.lat_deg.to_radians().cos())).to_degrees(),
            alt_m: self.alt_m - ned_m.z,
        }
    }

    /// NED of `other` from this point.
    #[must_use]
    pub fn ned_to(&self, other: &Geo) -> Vector3<f64> {
        let (rm, rn) = radii(self.lat_deg);
        Vector3::new(
            (other.lat_deg - self.lat_deg).to_radians() * rm,
            (other.lon_deg - self.lon_deg).to_radians() * rn * self.lat_deg.to_radians().cos(),
            self.alt_m - other.alt_m,
        )
    }

    /// From MAVLink's integer form: degE7, degE7, millimetres.
    #[must_use]
    pub fn from_int(lat_e7: i32, lon_e7: i32, alt_mm: i32) -> Geo {
        Geo {
            lat_deg: f64::from(lat_e7) * 1e-7,
            lon_deg: f64::from(lon_e7) * 1e-7,
            alt_m: f64::from(alt_mm) * 1e-3,
        }
    }

    /// MAVLink's integer form (degE7, degE7, mm), rounded and saturated.
    #[must_use]
    pub fn to_int(&self) -> (i32, i32, i32) {
        let r = |v: f64| v.round().clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32;
        (
            r(self.lat_deg * 1e7),
            r(self.lon_deg * 1e7),
            r(self.alt_m * 1e3),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_scale() {
        let home = DEFAULT_HOME;
        let ned = Vector3::new(1234.5, -678.9, -50.0);
        let p = home.offset(&ned);
        assert!((home.ned_to(&p) - ned).norm() < 1e-9);
        // One degree of latitude is about 111.2 km here.
        let north = home.ned_to(&Geo {
            lat_deg: home.lat_deg + 1e-3,
            ..home
        });
        assert!((north.x - 111.2).abs() < 0.3, "{}", north.x);
        let (la, lo, al) = p.to_int();
        let back = home.ned_to(&Geo::from_int(la, lo, al));
        assert!((back - ned).norm() < 0.02);
    }
}
