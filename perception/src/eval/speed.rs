//! Speed bins for split AP: how well moving objects are aligned in time is the point of TA-COOD.

/// static < 0.5 m/s (stopped, allowing creep at a light), slow < 30 km/h, fast >= 30 km/h.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum SpeedBin {
    Static,
    Slow,
    Fast,
}

impl SpeedBin {
    pub const ALL: [SpeedBin; 3] = [SpeedBin::Static, SpeedBin::Slow, SpeedBin::Fast];
    /// Upper bound of `Static`, m/s.
    pub const STATIC_MAX: f64 = 0.5;
    /// Upper bound of `Slow`, m/s (30 km/h: at 10 Hz an object moves 0.83 m per scan).
    pub const SLOW_MAX: f64 = 30.0 / 3.6;

    /// The bin of a ground speed in m/s.
    pub fn of(speed: f64) -> SpeedBin {
        if speed < Self::STATIC_MAX {
            SpeedBin::Static
        } else if speed < Self::SLOW_MAX {
            SpeedBin::Slow
        } else {
            SpeedBin::Fast
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            SpeedBin::Static => "static",
            SpeedBin::Slow => "slow",
            SpeedBin::Fast => "fast",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_split_at_their_documented_speeds() {
        assert_eq!(SpeedBin::of(0.0), SpeedBin::Static);
        assert_eq!(SpeedBin::of(0.49), SpeedBin::Static);
        assert_eq!(SpeedBin::of(0.5), SpeedBin::Slow);
        assert_eq!(SpeedBin::of(8.3), SpeedBin::Slow);
        assert_eq!(SpeedBin::of(8.34), SpeedBin::Fast);
        assert_eq!(SpeedBin::of(30.0), SpeedBin::Fast);
    }
}
