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

/// Turn a beam's hit into a point. The stream's consumption does not depend on the hit (two
/// uniforms and a normal per beam), so two casters that agree on geometry agree on noise.
pub fn measure(spec: &SensorSpec, ring: usize, azimuth: f64, t: f64, hit: Option<Hit>, rng: &mut impl Rng) -> Option<Point> {
    let drop = rng.random::<f64>();
    let noise = rng::normal(rng);
    let h = hit?;
    if h.range < spec.min_range || h.range > spec.max_range || drop < spec.dropout {
        return None;
    }
    let r = (h.range + spec.range_noise * noise).max(0.0);
    let d = spec.beam_direction(ring, azimuth);
    let intensity = h.surface.reflectivity() * h.cos_incidence.clamp(0.0, 1.0) * (-h.range / INTENSITY_FALLOFF).exp();
    Some(Point {
        xyz: [(r * d[0]) as f32, (r * d[1]) as f32, (r * d[2]) as f32],
        intensity: intensity as f32,
        t,
        ring: ring as u16,
        object: h.object,
    })
}
