//! Bird's-eye-view PNGs of a frame (as the paper's Figure 1): world points coloured by firing
//! time, observed boxes yellow, aligned boxes green, detections red; north up, centred on the
//! ego, one image per agent and one fused.

use crate::frames::FrameRecord;
use crate::geometry::Box3;
use image::{Rgb, RgbImage};

/// One agent's points, already in the world (see `lidar::undistort`).
pub struct Layer {
    pub agent: String,
    pub world: Vec<[f64; 3]>,
    pub times: Vec<f64>,
}

impl Layer {
    /// `agent`'s points (sensor frame at their own times) moved into the world, each with
    /// `sensor_pose_at` its own time.
    pub fn new<E>(
        agent: &str,
        points: &[crate::lidar::scan::Point],
        sensor_pose_at: impl Fn(f64) -> Result<crate::geometry::Pose, E>,
    ) -> Result<Layer, E> {
        let world = crate::lidar::undistort::points_in_frame(points, sensor_pose_at, None)?;
        Ok(Layer { agent: agent.to_string(), world, times: points.iter().map(|p| p.t).collect() })
    }
}

/// Metres per pixel and half-width of the view (m).
const RESOLUTION: f64 = 0.1;
const HALF_EXTENT: f64 = 60.0;
/// Points lower than this above the ground are drawn dim so objects stand out.
const LOW_POINT: f64 = 0.3;

const YELLOW: Rgb<u8> = Rgb([255, 220, 0]);
const GREEN: Rgb<u8> = Rgb([0, 230, 60]);
const RED: Rgb<u8> = Rgb([255, 40, 40]);

struct Canvas {
    img: RgbImage,
    centre: [f64; 2],
}

impl Canvas {
    fn new(centre: [f64; 2]) -> Canvas {
        let n = (2.0 * HALF_EXTENT / RESOLUTION) as u32;
        Canvas { img: RgbImage::new(n, n), centre }
    }

    fn pixel(&self, p: [f64; 2]) -> (i64, i64) {
        let n = self.img.width() as f64;
        (
            ((p[0] - self.centre[0] + HALF_EXTENT) / RESOLUTION) as i64,
            (n - (p[1] - self.centre[1] + HALF_EXTENT) / RESOLUTION) as i64,
        )
    }

    fn put(&mut self, (x, y): (i64, i64), c: Rgb<u8>) {
        if x >= 0 && y >= 0 && (x as u32) < self.img.width() && (y as u32) < self.img.height() {
            self.img.put_pixel(x as u32, y as u32, c);
        }
    }

    fn line(&mut self, a: [f64; 2], b: [f64; 2], c: Rgb<u8>) {
        let (pa, pb) = (self.pixel(a), self.pixel(b));
        let steps = (pb.0 - pa.0).abs().max((pb.1 - pa.1).abs()).max(1);
        for s in 0..=steps {
            let f = s as f64 / steps as f64;
            let p = (
                pa.0 + ((pb.0 - pa.0) as f64 * f).round() as i64,
                pa.1 + ((pb.1 - pa.1) as f64 * f).round() as i64,
            );
            self.put(p, c);
        }
    }

    fn bbox(&mut self, b: &Box3, c: Rgb<u8>) {
        let k = b.bev_corners();
        for i in 0..4 {
            self.line(k[i], k[(i + 1) % 4], c);
        }
        // Heading tick: centre to the middle of the front edge.
        self.line([b.x, b.y], [(k[0][0] + k[3][0]) / 2.0, (k[0][1] + k[3][1]) / 2.0], c);
    }

    fn points(&mut self, layer: &Layer, t0: f64, t1: f64) {
        for (p, t) in layer.world.iter().zip(&layer.times) {
            let f = if t1 > t0 { ((t - t0) / (t1 - t0)).clamp(0.0, 1.0) } else { 0.0 };
            let dim = if p[2] < LOW_POINT { 0.35 } else { 1.0 };
            let c = [f, 0.35 + 0.5 * (1.0 - f), 1.0 - f].map(|v| (255.0 * v * dim) as u8);
            self.put(self.pixel([p[0], p[1]]), Rgb(c));
        }
    }

    fn png(&self) -> Vec<u8> {
        let mut out = std::io::Cursor::new(Vec::new());
        self.img.write_to(&mut out, image::ImageFormat::Png).expect("PNG encodes to memory");
        out.into_inner()
    }
}

/// `(name, png)` for each agent and `"fused"`. `detections` are world boxes.
pub fn frame_pngs(
    record: &FrameRecord,
    layers: &[Layer],
    detections: Option<&[Box3]>,
) -> Vec<(String, Vec<u8>)> {
    let centre = record
        .objects
        .iter()
        .find(|o| o.is_ego)
        .map(|o| [o.box_aligned.x, o.box_aligned.y])
        .or_else(|| record.agents.first().map(|a| [a.sensor_pose_end.x, a.sensor_pose_end.y]))
        .unwrap_or([0.0, 0.0]);
    let all_t = layers.iter().flat_map(|l| l.times.iter().copied());
    let (t0, t1) = all_t.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| (a.min(t), b.max(t)));
    let draw = |selected: &[&Layer], agent: Option<&str>| {
        let mut c = Canvas::new(centre);
        for l in selected {
            c.points(l, t0, t1);
        }
        for o in record.objects.iter().filter(|o| !o.is_ego) {
            for ob in o
                .observed
                .iter()
                .filter(|ob| ob.num_points > 0 && agent.is_none_or(|a| a == ob.agent))
            {
                c.bbox(&ob.bbox, YELLOW);
            }
            c.bbox(&o.box_aligned, GREEN);
        }
        for d in detections.unwrap_or(&[]) {
            c.bbox(d, RED);
        }
        c.png()
    };
    let mut out: Vec<(String, Vec<u8>)> =
        layers.iter().map(|l| (l.agent.clone(), draw(&[l], Some(&l.agent)))).collect();
    out.push(("fused".into(), draw(&layers.iter().collect::<Vec<_>>(), None)));
    out
}
