//! WGS-84 geodetic <-> local ENU about a datum (map_3d, f64 throughout):
//! the one place the world frame meets the globe, for the estimators, the
//! simulated sensors and the drivers alike.

use hal::{EnuPoint, GeodeticPosition};

/// The origin of the local ENU world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalDatum {
    pub origin: GeodeticPosition,
}

impl LocalDatum {
    /// `None` for a position that is not a valid WGS-84 point.
    pub fn new(origin: GeodeticPosition) -> Option<Self> {
        origin.is_valid().then_some(LocalDatum { origin })
    }

    /// The configured datum (`sensors.gnss.datum`, whose range the
    /// configuration's validation has checked).
    pub fn from_config(d: &config::DatumConfig) -> Self {
        LocalDatum {
            origin: GeodeticPosition {
                latitude_deg: d.latitude_deg,
                longitude_deg: d.longitude_deg,
                altitude_m: d.altitude_m,
            },
        }
    }

    /// A point's local ENU coordinates, m; `None` for an invalid position.
    pub fn to_enu(&self, p: &GeodeticPosition) -> Option<EnuPoint> {
        if !p.is_valid() {
            return None;
        }
        let (e, n, u) = map_3d::geodetic2enu(
            p.latitude_deg.to_radians(),
            p.longitude_deg.to_radians(),
            p.altitude_m,
            self.origin.latitude_deg.to_radians(),
            self.origin.longitude_deg.to_radians(),
            self.origin.altitude_m,
            map_3d::Ellipsoid::WGS84,
        );
        let q = EnuPoint::new(e, n, u);
        q.is_finite().then_some(q)
    }

    pub fn to_geodetic(&self, p: EnuPoint) -> GeodeticPosition {
        let (lat, lon, alt) = map_3d::enu2geodetic(
            p.x,
            p.y,
            p.z,
            self.origin.latitude_deg.to_radians(),
            self.origin.longitude_deg.to_radians(),
            self.origin.altitude_m,
            map_3d::Ellipsoid::WGS84,
        );
        GeodeticPosition {
            latitude_deg: lat.to_degrees(),
            longitude_deg: lon.to_degrees(),
            altitude_m: alt,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn datum() -> LocalDatum {
        LocalDatum::new(GeodeticPosition {
            latitude_deg: -33.724223,
            longitude_deg: 150.679736,
            altitude_m: 0.0,
        })
        .unwrap()
    }

    #[test]
    fn north_is_plus_y_and_round_trips() {
        let d = datum();
        let p = d.to_geodetic(EnuPoint::new(0.0, 10.0, 0.0));
        assert!(
            p.latitude_deg > d.origin.latitude_deg,
            "north raises latitude"
        );
        let back = d.to_enu(&p).unwrap();
        assert!(back.x.abs() < 1e-6 && (back.y - 10.0).abs() < 1e-6 && back.z.abs() < 1e-6);
        let e = d
            .to_enu(&d.to_geodetic(EnuPoint::new(25.0, -3.0, 1.0)))
            .unwrap();
        assert!((e.x - 25.0).abs() < 1e-6 && (e.y + 3.0).abs() < 1e-6);
    }

    #[test]
    fn invalid_positions_are_refused() {
        let d = datum();
        let bad = GeodeticPosition {
            latitude_deg: f64::NAN,
            ..d.origin
        };
        assert!(d.to_enu(&bad).is_none());
        assert!(LocalDatum::new(bad).is_none());
    }
}
