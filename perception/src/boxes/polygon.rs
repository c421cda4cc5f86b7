//! Convex polygons in the plane: Sutherland-Hodgman clipping and shoelace area.

/// A polygon as its vertices in order (either orientation for [`area`]; counter-clockwise for
/// [`clip_convex`]'s clip polygon).
pub type Polygon = Vec<[f64; 2]>;

/// Area of a simple polygon (shoelace formula), always >= 0.
pub fn area(poly: &[[f64; 2]]) -> f64 {
    let n = poly.len();
    if n < 3 {
        return 0.0;
    }
    let twice: f64 = (0..n)
        .map(|i| {
            let (p, q) = (poly[i], poly[(i + 1) % n]);
            p[0] * q[1] - q[0] * p[1]
        })
        .sum();
    twice.abs() / 2.0
}

/// `subject` clipped to the convex, counter-clockwise polygon `clip` (Sutherland-Hodgman).
/// For a convex `subject` the result is the exact intersection polygon (possibly empty).
pub fn clip_convex(subject: &[[f64; 2]], clip: &[[f64; 2]]) -> Polygon {
    let mut out: Polygon = subject.to_vec();
    for i in 0..clip.len() {
        if out.is_empty() {
            break;
        }
        let (a, b) = (clip[i], clip[(i + 1) % clip.len()]);
        let input = std::mem::take(&mut out);
        for j in 0..input.len() {
            let (p, q) = (input[j], input[(j + 1) % input.len()]);
            let (sp, sq) = (side(a, b, p), side(a, b, q));
            if sp >= 0.0 {
                out.push(p);
            }
            // Strict sign change: the edge p->q crosses the clip line.
            if (sp >= 0.0) != (sq >= 0.0) {
                let t = sp / (sp - sq);
                out.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
            }
        }
    }
    out
}

/// Twice the signed area of (a, b, p): > 0 when p is left of the directed line a -> b.
fn side(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

#[cfg(test)]
mod tests {
    use super::*;

    const UNIT: [[f64; 2]; 4] = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];

    #[test]
    fn shoelace_ignores_orientation() {
        let cw: Vec<_> = UNIT.iter().rev().copied().collect();
        assert!((area(&UNIT) - 1.0).abs() < 1e-12);
        assert!((area(&cw) - 1.0).abs() < 1e-12);
        assert_eq!(area(&UNIT[..2]), 0.0);
    }

    #[test]
    fn clipping_overlapping_squares_gives_their_overlap() {
        let shifted = UNIT.map(|[x, y]| [x + 0.5, y + 0.25]);
        let inter = clip_convex(&shifted, &UNIT);
        assert!((area(&inter) - 0.5 * 0.75).abs() < 1e-12);
    }

    #[test]
    fn clipping_disjoint_squares_is_empty() {
        let far = UNIT.map(|[x, y]| [x + 3.0, y]);
        assert!(area(&clip_convex(&far, &UNIT)) < 1e-12);
    }
}
