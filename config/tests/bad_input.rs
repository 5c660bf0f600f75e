//! Configuration files with wrong values never panic the loader, and what
//! it accepts passes validation.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use config::Config;
use proptest::prelude::*;

fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        (-1e9f64..1e9).prop_map(|v| format!("{v:?}")),
        (-5i64..5000).prop_map(|v| v.to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("1e308".to_string()),
        Just("-0.0".to_string()),
        Just("\"x\"".to_string()),
    ]
}

/// (table, key) pairs from the default file: every numeric setting.
fn numeric_keys() -> Vec<(String, String)> {
    let text = Config::default_toml();
    let mut table = String::new();
    let mut out = Vec::new();
    for line in text.lines() {
        let l = line.trim();
        if l.starts_with('[') {
            table = l.trim_matches(|c| c == '[' || c == ']').to_string();
        } else if let Some((k, v)) = l.split_once('=') {
            let v = v.trim();
            if v.parse::<f64>().is_ok() {
                out.push((table.clone(), k.trim().to_string()));
            }
        }
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn any_numeric_setting_set_to_anything_loads_valid_or_errs(
        pick in prop::collection::vec((any::<prop::sample::Index>(), number()), 1..4)
    ) {
        let keys = numeric_keys();
        prop_assume!(!keys.is_empty());
        let mut text = String::new();
        for (i, v) in pick {
            let (t, k) = &keys[i.index(keys.len())];
            text.push_str(&format!("[{t}]\n{k} = {v}\n"));
        }
        match Config::from_toml_str(&text, "c.toml") {
            Ok(c) => prop_assert!(c.validate().is_ok()),
            Err(e) => prop_assert!(e.to_string().contains("c.toml"), "{e}"),
        }
    }

    #[test]
    fn arbitrary_text_never_panics_the_loader(text in "\\PC{0,200}") {
        if let Ok(c) = Config::from_toml_str(&text, "junk.toml") {
            prop_assert!(c.validate().is_ok());
        }
    }
}
