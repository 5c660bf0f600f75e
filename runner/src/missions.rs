//! The experiments' missions, in one place for the CLI and the tests: the
//! paper's hit and the random missions, split by seed into a test set (the
//! reported tables) and a training set (the tuner's), disjoint.

use mission::{Direction, Disturbance, Mission, Piece};
use rand::{Rng, SeedableRng};

/// The experiments' random missions (the test set) are of seeds from here.
pub const TEST_SEED_BASE: u64 = 1000;
/// The tuner's training missions are of seeds from here; fewer than 1000
/// test missions never meet them.
pub const TRAIN_SEED_BASE: u64 = 2000;

/// A seed set that would reach into the other set.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{n} test missions (seeds {TEST_SEED_BASE}..{end}) would reach the training seeds from {TRAIN_SEED_BASE}: at most {max} test missions", end = TEST_SEED_BASE + *n as u64, max = TRAIN_SEED_BASE - TEST_SEED_BASE)]
pub struct SeedOverlap {
    pub n: usize,
}

/// The seeds of `n` test missions, refused when they would reach the
/// training set: the experiments and the tuner's held-out score take them
/// from here, so no figure is ever reported on a mission it was tuned on.
pub fn test_seeds(n: usize) -> Result<std::ops::Range<u64>, SeedOverlap> {
    let end = TEST_SEED_BASE.saturating_add(n as u64);
    if end > TRAIN_SEED_BASE {
        return Err(SeedOverlap { n });
    }
    Ok(TEST_SEED_BASE..end)
}

/// The seeds of `n` training missions (above every test seed).
pub fn training_seeds(n: usize) -> std::ops::Range<u64> {
    TRAIN_SEED_BASE..TRAIN_SEED_BASE.saturating_add(n as u64)
}

/// A random mission as the paper's statistical evaluation: 3 to 6 segments,
/// arcs of radius 10-30 m, lines of 10-40 m.
pub fn random_mission(seed: u64) -> Mission {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let n = rng.random_range(3..=6);
    let pieces: Vec<Piece> = (0..n)
        .map(|_| {
            if rng.random_bool(0.5) {
                Piece::Line {
                    length_m: rng.random_range(10.0..=40.0),
                }
            } else {
                let angle: f64 = rng.random_range(45.0_f64..=180.0).to_radians();
                Piece::Arc {
                    radius_m: rng.random_range(10.0..=30.0),
                    angle_rad: if rng.random_bool(0.5) { angle } else { -angle },
                }
            }
        })
        .collect();
    Mission::from_pieces(&format!("random-{seed}"), [0.0, 0.0], 0.0, 1.0, &pieces)
}

/// The paper's circle with its 1 kN, 0.5 s hit from the left at 40 s.
pub fn circle_hit() -> Mission {
    let mut m = Mission::paper_circle();
    m.name = "paper-circle-hit".into();
    m.disturbances.push(Disturbance {
        at_s: 40.0,
        force_n: 1000.0,
        duration_s: 0.5,
        direction: Direction::Left,
    });
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_seeds_never_reach_the_training_seeds() {
        assert_eq!(test_seeds(60), Ok(1000..1060));
        assert_eq!(test_seeds(1000), Ok(1000..2000));
        let e = test_seeds(1001).expect_err("an overlap");
        assert!(e.to_string().contains("at most 1000"), "{e}");
        let train = training_seeds(500);
        assert!(test_seeds(1000).is_ok_and(|t| t.end <= train.start));
    }
}
