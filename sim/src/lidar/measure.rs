//! From a ray's first hit to a return: range limits, dropout, range noise, intensity.

use super::preset::SensorSpec;
use super::rng;
use super::scan::Point;
use crate::trajectory::ObjectId;
use crate::world::Surface;
use rand::Rng;

/// The first surface along a ray.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance from the optical centre (m).
    pub range: f64,
    pub object: ObjectId,
    pub surface: Surface,
    /// |cos| of the angle between the ray and the surface normal.
    pub cos_incidence: f64,
}

/// Attenuation length of the intensity model (m).
const INTENSITY_FALLOFF: f64 = 200.0;

/// Turn a beam's hit into a point; `dir` is the beam's unit direction in the sensor frame.
/// The stream's consumption does not depend on the hit (two u32 per beam), so two
/// casters that agree on geometry agree on noise.
pub fn measure(spec: &SensorSpec, ring: usize, dir: [f64; 3], t: f64, hit: Option<Hit>, rng: &mut impl Rng) -> Option<Point> {
    // 32-bit uniforms in (0, 1): ample resolution for a dropout test and noise to 6 sigma.
    let unit = |x: u32| (x as f64 + 0.5) * (1.0 / 4_294_967_296.0);
    let drop = unit(rng.random::<u32>());
    let u = unit(rng.random::<u32>());
    let h = hit?;
    if h.range < spec.min_range || h.range > spec.max_range || drop < spec.dropout {
        return None;
    }
    let noise = if spec.range_noise > 0.0 { spec.range_noise * rng::normal_from(u) } else { 0.0 };
    let r = (h.range + noise).max(0.0);
    let intensity = h.surface.reflectivity() * h.cos_incidence.clamp(0.0, 1.0) * (-h.range / INTENSITY_FALLOFF).exp();
    Some(Point {
        xyz: [(r * dir[0]) as f32, (r * dir[1]) as f32, (r * dir[2]) as f32],
        intensity: intensity as f32,
        t,
        ring: ring as u16,
        object: h.object,
    })
}
