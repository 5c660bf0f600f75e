//! PX4's local origin placed in our ENU world, and kept placed.
//!
//! PX4 gives its altitudes above mean sea level: EKF2 takes the receiver's
//! `altitude_msl_m` and GPS_GLOBAL_ORIGIN carries the EKF's `ref_alt`
//! (PX4-Autopilot `src/modules/ekf2/EKF2.cpp` UpdateGpsSample,
//! `src/modules/mavlink/streams/GPS_GLOBAL_ORIGIN.hpp`). Our datum is
//! above the WGS-84 ellipsoid (a NavSatFix's altitude). The two differ by
//! the geoid's height, 20-30 m in many places, which PX4's own GPS_RAW_INT
//! tells (`alt_ellipsoid - alt`, `streams/GPS_RAW_INT.hpp`).
//!
//! GPS_GLOBAL_ORIGIN is PX4's EKF origin; HOME_POSITION is where it armed,
//! with home's local position: the origin is home less that. PX4 sends
//! GPS_GLOBAL_ORIGIN once it has one, again when it changes (a new
//! `ref_timestamp`: an origin reset or a reboot), and on request.

use geodesy::LocalDatum;
use hal::{AmslPosition, EnuPoint, NedPoint};

use super::wire::{LocalOrigin, Report};

/// Where the vehicle says its local origin is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleOrigin {
    /// "GPS_GLOBAL_ORIGIN", "HOME_POSITION" or "parameter".
    pub source: &'static str,
    /// The reported point.
    pub amsl: AmslPosition,
    /// Where that point is in PX4's local frame (home's position; zero for
    /// the EKF origin itself).
    pub local: NedPoint,
    /// When PX4 set it, µs since its boot (GPS_GLOBAL_ORIGIN only).
    pub set_us: Option<u64>,
}

impl VehicleOrigin {
    /// An origin given by the operator, `[lat, lon, alt above mean sea level]`.
    pub fn given(amsl: AmslPosition) -> Self {
        VehicleOrigin {
            source: "parameter",
            amsl,
            local: NedPoint::new(0.0, 0.0, 0.0),
            set_us: None,
        }
    }

    /// The EKF origin in the datum's ENU, the geoid `geoid_height_m` above
    /// the ellipsoid; `None` for a point the datum cannot place.
    pub fn enu(&self, datum: &LocalDatum, geoid_height_m: f64) -> Option<EnuPoint> {
        let reported = datum.to_enu(&self.amsl.above_ellipsoid(geoid_height_m))?;
        Some(reported - self.local.to_enu().coords())
    }

    /// Whether `other` is a different origin (PX4 re-sends the same one).
    fn differs(&self, other: &VehicleOrigin) -> bool {
        const MM: f64 = 1e-3;
        let (a, b) = (&self.amsl, &other.amsl);
        self.set_us != other.set_us
            || (a.latitude_deg - b.latitude_deg).abs() > 1e-7
            || (a.longitude_deg - b.longitude_deg).abs() > 1e-7
            || (a.altitude_amsl_m - b.altitude_amsl_m).abs() > MM
    }
}

/// How the origin was placed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placed {
    pub origin: LocalOrigin,
    pub from: VehicleOrigin,
    pub geoid_height_m: f64,
    /// "GPS_RAW_INT" or "configuration".
    pub geoid_source: &'static str,
}

/// Why the origin cannot be placed yet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Unplaced {
    #[error("the vehicle sent neither GPS_GLOBAL_ORIGIN nor HOME_POSITION")]
    NoOrigin,
    #[error("no geoid height: PX4's GPS_RAW_INT carried no alt_ellipsoid (give [uav_link] geoid_height_m)")]
    NoGeoid,
    #[error("the origin is not a point the datum can place")]
    Invalid,
}

/// What the driver knows of the vehicle's origin and geoid.
#[derive(Debug, Clone, Default)]
pub struct OriginBook {
    /// The best origin heard: GPS_GLOBAL_ORIGIN over HOME_POSITION.
    heard: Option<VehicleOrigin>,
    pub geoid_heard_m: Option<f64>,
    /// The receiver's latest word on its fix (GPS_RAW_INT).
    pub gnss_fix_3d: Option<bool>,
    placed: Option<(LocalDatum, Placed)>,
    /// Times the placed origin moved because PX4's did.
    pub changes: u64,
}

impl OriginBook {
    pub fn heard(&self) -> Option<VehicleOrigin> {
        self.heard
    }

    pub fn placed(&self) -> Option<Placed> {
        self.placed.map(|(_, p)| p)
    }

    /// Takes a report; a new local origin when PX4's EKF origin moved
    /// under a placed one.
    pub fn note(&mut self, r: &Report) -> Option<LocalOrigin> {
        match *r {
            Report::GlobalOrigin { amsl, set_us } => self.hear(VehicleOrigin {
                source: "GPS_GLOBAL_ORIGIN",
                amsl,
                local: NedPoint::new(0.0, 0.0, 0.0),
                set_us: Some(set_us),
            }),
            Report::Home { amsl, local }
                if self.heard.is_none_or(|o| o.source != "GPS_GLOBAL_ORIGIN") =>
            {
                self.heard = Some(VehicleOrigin {
                    source: "HOME_POSITION",
                    amsl,
                    local,
                    set_us: None,
                });
                None
            }
            Report::Gnss {
                fix_3d,
                geoid_height_m,
            } => {
                self.gnss_fix_3d = Some(fix_3d);
                self.geoid_heard_m = geoid_height_m.or(self.geoid_heard_m);
                None
            }
            _ => None,
        }
    }

    fn hear(&mut self, o: VehicleOrigin) -> Option<LocalOrigin> {
        self.heard = Some(o);
        let (datum, was) = self.placed?;
        if was.from.source == "parameter" || !was.from.differs(&o) {
            return None;
        }
        let origin = LocalOrigin {
            enu: o.enu(&datum, was.geoid_height_m)?,
        };
        tracing::warn!(
            old = ?was.origin.enu.to_array(),
            new = ?origin.enu.to_array(),
            "PX4's EKF origin changed (an origin reset or a reboot): placed again"
        );
        self.placed = Some((
            datum,
            Placed {
                origin,
                from: o,
                ..was
            },
        ));
        self.changes += 1;
        Some(origin)
    }

    /// Places the origin against `datum`: `given` (the operator's) or the
    /// vehicle's, with the geoid PX4's receiver reports, else `configured`.
    pub fn place(
        &mut self,
        datum: LocalDatum,
        given: Option<AmslPosition>,
        configured_geoid_m: Option<f64>,
    ) -> Result<Placed, Unplaced> {
        let from = given
            .map(VehicleOrigin::given)
            .or(self.heard)
            .ok_or(Unplaced::NoOrigin)?;
        let (geoid_height_m, geoid_source) = match (self.geoid_heard_m, configured_geoid_m) {
            (Some(n), c) => {
                if let Some(c) = c.filter(|c| (c - n).abs() > 1.0) {
                    tracing::warn!(
                        heard = n,
                        configured = c,
                        "geoid height: PX4's GPS_RAW_INT taken over the configuration"
                    );
                }
                (n, "GPS_RAW_INT")
            }
            (None, Some(c)) => (c, "configuration"),
            (None, None) => return Err(Unplaced::NoGeoid),
        };
        let enu = from.enu(&datum, geoid_height_m).ok_or(Unplaced::Invalid)?;
        let p = Placed {
            origin: LocalOrigin { enu },
            from,
            geoid_height_m,
            geoid_source,
        };
        self.placed = Some((datum, p));
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn datum() -> LocalDatum {
        LocalDatum::from_config(&config::DatumConfig::default())
    }

    fn report_origin(d: &LocalDatum, enu: EnuPoint, geoid: f64, set_us: u64) -> Report {
        let amsl = d.to_geodetic(enu).above_mean_sea_level(geoid);
        Report::GlobalOrigin { amsl, set_us }
    }

    #[test]
    fn the_geoid_height_turns_pxs_altitude_into_the_datums() {
        let d = datum();
        let mut b = OriginBook::default();
        b.note(&report_origin(&d, EnuPoint::new(3.0, -4.0, 0.0), 25.0, 7));
        assert_eq!(b.place(d, None, None), Err(Unplaced::NoGeoid));
        b.note(&Report::Gnss {
            fix_3d: true,
            geoid_height_m: Some(25.0),
        });
        let p = b.place(d, None, Some(10.0)).unwrap();
        assert_eq!(p.geoid_source, "GPS_RAW_INT", "PX4's own word first");
        let e = p.origin.enu;
        assert!((e - EnuPoint::new(3.0, -4.0, 0.0)).norm() < 1e-6, "{e:?}");
        // Without the geoid the origin would be 25 m under the water.
        let naive = d
            .to_enu(&b.heard().unwrap().amsl.above_ellipsoid(0.0))
            .unwrap();
        assert!((naive.z + 25.0).abs() < 1e-3, "{naive:?}");
    }

    #[test]
    fn home_less_its_local_position_is_the_origin() {
        let d = datum();
        let mut b = OriginBook::default();
        let home = EnuPoint::new(10.0, 5.0, 2.0);
        let amsl = d.to_geodetic(home).above_mean_sea_level(22.0);
        // Home is 10 m east, 5 m north and 2 m up of the EKF origin.
        let local = NedPoint::new(5.0, 10.0, -2.0);
        b.note(&Report::Home { amsl, local });
        let p = b.place(d, None, Some(22.0)).unwrap();
        assert_eq!(p.from.source, "HOME_POSITION");
        assert_eq!(p.geoid_source, "configuration");
        assert!(
            p.origin.enu.to_array().iter().all(|v| v.abs() < 1e-6),
            "{p:?}"
        );
        // GPS_GLOBAL_ORIGIN, once it comes, is preferred; home never replaces it.
        b.note(&report_origin(&d, EnuPoint::new(1.0, 0.0, 0.0), 22.0, 9));
        b.note(&Report::Home { amsl, local });
        assert_eq!(b.heard().unwrap().source, "GPS_GLOBAL_ORIGIN");
    }

    #[test]
    fn a_new_ekf_origin_moves_the_placed_one_and_the_same_one_does_not() {
        let d = datum();
        let mut b = OriginBook::default();
        b.note(&report_origin(&d, EnuPoint::new(0.0, 0.0, 0.0), 25.0, 7));
        b.place(d, None, Some(25.0)).unwrap();
        assert!(b
            .note(&report_origin(&d, EnuPoint::new(0.0, 0.0, 0.0), 25.0, 7))
            .is_none());
        let moved = b
            .note(&report_origin(
                &d,
                EnuPoint::new(8.0, 2.0, 0.0),
                25.0,
                90_000_000,
            ))
            .expect("a new origin");
        assert!((moved.enu - EnuPoint::new(8.0, 2.0, 0.0)).norm() < 1e-6);
        assert_eq!(b.changes, 1);
    }

    #[test]
    fn an_operators_origin_is_kept_whatever_the_vehicle_says() {
        let d = datum();
        let mut b = OriginBook::default();
        let given = d
            .to_geodetic(EnuPoint::new(1.0, 1.0, 0.0))
            .above_mean_sea_level(25.0);
        b.place(d, Some(given), Some(25.0)).unwrap();
        assert!(b
            .note(&report_origin(&d, EnuPoint::new(50.0, 0.0, 0.0), 25.0, 3))
            .is_none());
        assert_eq!(b.changes, 0);
    }
}
