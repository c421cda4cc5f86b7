//! Deterministic random streams: one per (purpose, sensor, revolution, column), derived from
//! the scenario seed, so results do not depend on thread scheduling or casting order.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

pub const PHASE: u64 = 1;
pub const MEASUREMENT: u64 = 2;
pub const BUILDINGS: u64 = 3;

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

pub fn stream(seed: u64, purpose: u64, sensor: u64, revolution: i64, column: u64) -> ChaCha8Rng {
    let mut h = splitmix(seed);
    for v in [purpose, sensor, revolution as u64, column] {
        h = splitmix(h ^ v);
    }
    ChaCha8Rng::seed_from_u64(h)
}

/// A standard normal from two uniforms in [0, 1) (Box-Muller).
pub fn normal_from(u1: f64, u2: f64) -> f64 {
    (-2.0 * (1.0 - u1).ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}
