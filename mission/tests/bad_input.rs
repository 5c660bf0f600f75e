//! Mission files, hand-written or corrupted, never panic the parser: a
//! mission comes back checked (finite, a path to follow) or an error that
//! names the file.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use mission::{Mission, Reference};
use proptest::prelude::*;

/// Numbers as a hand-edited file may hold them, the awkward ones included.
fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        // Sane values, often enough that whole missions parse.
        6 => (0.1f64..3.0).prop_map(|v| format!("{v:?}")),
        3 => (3.0f64..60.0).prop_map(|v| format!("{v:?}")),
        1 => (-1e6f64..1e6).prop_map(|v| format!("{v:?}")),
        1 => (-50i64..400).prop_map(|v| v.to_string()),
        1 => prop::sample::select(vec!["nan", "inf", "-inf", "1e308", "0", "\"ten\"", "[]"])
            .prop_map(String::from),
    ]
}

fn segment() -> impl Strategy<Value = String> {
    prop_oneof![
        number().prop_map(|l| format!("{{ line = {{ length = {l} }} }}")),
        (number(), number())
            .prop_map(|(r, a)| format!("{{ arc = {{ radius = {r}, angle_deg = {a} }} }}")),
    ]
}

fn fault() -> impl Strategy<Value = String> {
    let kind = prop_oneof![
        Just("uav_lost"),
        Just("gnss_dropout"),
        Just("imu_invalid"),
        Just("thruster_failure"),
        Just("link_delay"),
        Just("tether_slack"),
        Just("gust"),
        Just("volcano"),
    ];
    let extra = prop_oneof![
        Just(String::new()),
        Just("side = \"port\"\n".to_string()),
        Just("imu = \"frozen\"\n".to_string()),
        number().prop_map(|n| format!("delay_ms = {n}\n")),
        (number(), number()).prop_map(|(s, d)| format!("speed_m_s = {s}\ndirection_deg = {d}\n")),
        number().prop_map(|n| format!("force_n = {n}\n")),
    ];
    (kind, number(), number(), extra).prop_map(|(k, a, d, e)| {
        format!("[[fault]]\nkind = \"{k}\"\nat_s = {a}\nduration_s = {d}\n{e}")
    })
}

fn mission_text() -> impl Strategy<Value = String> {
    (
        number(),
        number(),
        number(),
        prop::collection::vec(segment(), 0..5),
        prop::collection::vec(fault(), 0..3),
        prop::option::of((number(), number(), number())),
    )
        .prop_map(|(x, h, v, segs, faults, dist)| {
            let mut t = format!(
                "[path]\nstart = [{x}, 0.0]\nheading_deg = {h}\nspeed = {v}\nsegments = [{}]\n",
                segs.join(", ")
            );
            if let Some((a, f, d)) = dist {
                t.push_str(&format!(
                    "[[disturbance]]\nat_s = {a}\nforce_n = {f}\nduration_s = {d}\ndirection = \"left\"\n"
                ));
            }
            for f in faults {
                t.push_str(&f);
            }
            t
        })
}

fn check(m: &Mission) {
    let len = m.path.length_m();
    assert!(len.is_finite() && len > 0.0, "path length {len}");
    assert!(m.speed_m_s.is_finite() && m.speed_m_s > 0.0);
    let r = Reference {
        path: m.path.clone(),
        speed_m_s: m.speed_m_s,
    };
    let d = r.duration_s();
    assert!(d.is_finite());
    for k in 0..=8 {
        let s = r.at(d * f64::from(k) / 8.0);
        assert!(s.position.is_finite() && s.velocity.is_finite(), "{s:?}");
    }
    for f in &m.faults {
        assert!(f.at_s.is_finite() && f.duration_s.is_finite() && f.duration_s > 0.0);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    #[test]
    fn structured_mission_files_give_a_checked_mission_or_a_clear_error(text in mission_text()) {
        match Mission::from_toml_str(&text, "p.toml", "p") {
            Ok(m) => check(&m),
            Err(e) => prop_assert!(e.to_string().starts_with("p.toml"), "{e}"),
        }
    }

    #[test]
    fn arbitrary_text_never_panics_the_parser(text in "\\PC{0,300}") {
        if let Ok(m) = Mission::from_toml_str(&text, "junk.toml", "junk") {
            check(&m);
        }
    }
}

#[test]
fn every_shipped_mission_file_parses() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../missions");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).expect("missions/") {
        let p = entry.expect("entry").path();
        if p.extension().is_some_and(|e| e == "toml") {
            let m = Mission::load(&p).unwrap_or_else(|e| panic!("{e}"));
            check(&m);
            n += 1;
        }
    }
    assert!(n >= 5, "{n} mission files");
}
