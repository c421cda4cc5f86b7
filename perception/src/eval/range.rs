//! The evaluation range: an axis-aligned box in the ego sensor frame at `t_aligned` that box
//! centres (x, y AND z) must lie in to be scored.

use sim::geometry::Box3;
use std::str::FromStr;

/// `[x0, y0, z0]` to `[x1, y1, z1]`, bounds included.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvalRange {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl EvalRange {
    /// The paper's OPV2Vt range: x +-140.8 m, y +-38.4 m, z [-3, 1] m.
    pub const OPV2VT: EvalRange = EvalRange { min: [-140.8, -38.4, -3.0], max: [140.8, 38.4, 1.0] };

    pub fn contains(&self, b: &Box3) -> bool {
        [b.x, b.y, b.z]
            .iter()
            .zip(self.min.iter().zip(&self.max))
            .all(|(c, (lo, hi))| lo <= c && c <= hi)
    }

    /// `[x0, y0, z0, x1, y1, z1]`.
    pub fn to_array(&self) -> [f64; 6] {
        let (a, b) = (self.min, self.max);
        [a[0], a[1], a[2], b[0], b[1], b[2]]
    }
}

impl Default for EvalRange {
    fn default() -> Self {
        EvalRange::OPV2VT
    }
}

impl FromStr for EvalRange {
    type Err = String;

    /// `x0,y0,z0,x1,y1,z1` in metres, each lower bound below its upper bound.
    fn from_str(s: &str) -> Result<Self, String> {
        let v: Vec<f64> = s
            .split(',')
            .map(|p| p.trim().parse::<f64>().map_err(|_| format!("`{}` is not a number", p.trim())))
            .collect::<Result<_, _>>()?;
        if v.len() != 6 {
            return Err(format!("expected 6 numbers x0,y0,z0,x1,y1,z1, got {}", v.len()));
        }
        if v.iter().any(|x| !x.is_finite()) {
            return Err("bounds must be finite numbers".into());
        }
        let r = EvalRange { min: [v[0], v[1], v[2]], max: [v[3], v[4], v[5]] };
        if (0..3).any(|i| r.min[i] >= r.max[i]) {
            return Err(
                "each lower bound (x0, y0, z0) must be below its upper bound (x1, y1, z1)".into()
            );
        }
        Ok(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(x: f64, y: f64, z: f64) -> Box3 {
        Box3 { x, y, z, l: 4.0, w: 2.0, h: 1.5, yaw: 0.0 }
    }

    #[test]
    fn range_filters_on_z_too() {
        let r: EvalRange = "-10,-5,-3,10,5,1".parse().unwrap();
        assert!(r.contains(&at(0.0, 0.0, -1.0)));
        assert!(r.contains(&at(10.0, -5.0, 1.0)), "bounds are included");
        assert!(!r.contains(&at(0.0, 0.0, 1.5)), "above the z range");
        assert!(!r.contains(&at(0.0, 0.0, -3.5)), "below the z range");
        assert!(!r.contains(&at(10.5, 0.0, 0.0)));
        assert!(!r.contains(&at(0.0, -5.1, 0.0)));
    }

    #[test]
    fn parse_rejects_malformed_ranges() {
        assert!("1,2,3".parse::<EvalRange>().unwrap_err().contains("6 numbers"));
        assert!("a,0,0,1,1,1".parse::<EvalRange>().unwrap_err().contains("`a`"));
        assert!("0,0,0,1,-1,1".parse::<EvalRange>().unwrap_err().contains("lower bound"));
        assert!("0,0,0,1,NaN,1".parse::<EvalRange>().unwrap_err().contains("finite"));
        assert_eq!("-140.8,-38.4,-3,140.8,38.4,1".parse::<EvalRange>().unwrap(), EvalRange::OPV2VT);
    }
}
