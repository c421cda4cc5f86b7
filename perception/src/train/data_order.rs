//! Seeded data order and per-step randomness, both pure functions of (seed, step).

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Epoch-wise shuffles of `n` samples: sample `i` of the run is `perm(i / n)[i % n]`.
#[derive(Debug, Clone)]
pub struct DataOrder {
    seed: u64,
    n: usize,
    cached: Option<(u64, Vec<usize>)>,
}

impl DataOrder {
    pub fn new(seed: u64, n: usize) -> Self {
        assert!(n > 0, "a data order needs at least one sample");
        DataOrder { seed, n, cached: None }
    }

    /// The dataset index of the `i`-th sample drawn in the run.
    pub fn sample(&mut self, i: u64) -> usize {
        let epoch = i / self.n as u64;
        if self.cached.as_ref().is_none_or(|(e, _)| *e != epoch) {
            let mut perm: Vec<usize> = (0..self.n).collect();
            perm.shuffle(&mut stream(self.seed, 0x5eed_0000_0000 + epoch));
            self.cached = Some((epoch, perm));
        }
        self.cached.as_ref().expect("cached above").1[(i % self.n as u64) as usize]
    }
}

/// The random stream of training step `step` (augmentation, sampling).
pub fn step_rng(seed: u64, step: u64) -> ChaCha8Rng {
    stream(seed, step)
}

fn stream(seed: u64, id: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(id);
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_epoch_is_a_permutation_and_epochs_differ() {
        let mut o = DataOrder::new(9, 10);
        let e0: Vec<usize> = (0..10).map(|i| o.sample(i)).collect();
        let e1: Vec<usize> = (10..20).map(|i| o.sample(i)).collect();
        let mut s = e0.clone();
        s.sort();
        assert_eq!(s, (0..10).collect::<Vec<_>>());
        assert_ne!(e0, e1);
        // Random access gives the same answers as sequential access (what resuming relies on).
        assert_eq!(DataOrder::new(9, 10).sample(13), e1[3]);
    }
}
