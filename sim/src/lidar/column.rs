//! What the beams of one column share: the channels' constants, the column's geometry (optical
//! centre, azimuth and up axes at its instant) and each beam's nearest hit so far.

/// The channels' constants, in ring order (elevations ascending, so `tan` ascends).
pub struct Rings {
    pub sin: Vec<f64>,
    pub cos: Vec<f64>,
    pub tan: Vec<f64>,
    pub inv_sin: Vec<f64>,
    pub inv_cos: Vec<f64>,
}

impl Rings {
    pub fn new(elevations: &[f64]) -> Rings {
        let sc: Vec<(f64, f64)> = elevations.iter().map(|e| e.sin_cos()).collect();
        Rings {
            sin: sc.iter().map(|p| p.0).collect(),
            cos: sc.iter().map(|p| p.1).collect(),
            tan: sc.iter().map(|p| p.0 / p.1).collect(),
            inv_sin: sc.iter().map(|p| 1.0 / p.0).collect(),
            inv_cos: sc.iter().map(|p| 1.0 / p.1).collect(),
        }
    }

    pub fn len(&self) -> usize {
        self.tan.len()
    }

    pub fn is_empty(&self) -> bool {
        self.tan.is_empty()
    }

    /// The first ring whose tan is >= x.
    #[inline]
    pub fn lower(&self, x: f64) -> usize {
        self.tan.partition_point(|t| *t < x)
    }

    /// The first ring whose tan is > x.
    #[inline]
    pub fn upper(&self, x: f64) -> usize {
        self.tan.partition_point(|t| *t <= x)
    }
}

/// One column's geometry: optical centre `o`, the column plane's in-plane axes (azimuth `u`,
/// sensor up `v`), the instant the scene is posed at and the sensor's range.
pub struct Column {
    pub o: [f64; 3],
    pub u: [f64; 3],
    pub v: [f64; 3],
    pub t_pose: f64,
    pub max_range: f64,
}

/// No hit on this beam (yet).
pub const NO_HIT: u32 = u32::MAX;
/// The beam's hit is the ground plane.
pub const GROUND: u32 = u32::MAX - 1;

/// Each beam's nearest hit so far: range (the sensor's max range while none), what it hit (a
/// target index, `GROUND` or `NO_HIT`) and |cos| of the incidence angle.
pub struct Best {
    pub range: Vec<f64>,
    pub target: Vec<u32>,
    pub cos: Vec<f64>,
}

impl Best {
    pub fn new(n: usize) -> Best {
        Best { range: vec![0.0; n], target: vec![NO_HIT; n], cos: vec![0.0; n] }
    }

    #[inline]
    pub fn set(&mut self, i: usize, range: f64, target: u32, cos: f64) {
        self.range[i] = range;
        self.target[i] = target;
        self.cos[i] = cos;
    }

    /// The largest horizontal distance any beam can still find a nearer surface at.
    pub fn reach(&self, rings: &Rings) -> f64 {
        self.range.iter().zip(&rings.cos).map(|(r, c)| r * c).fold(0.0, f64::max)
    }
}
