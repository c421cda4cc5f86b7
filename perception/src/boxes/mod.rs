//! Oriented-box geometry shared by the detection heads and scoring: the project's one rotated
//! BEV IoU (exact convex polygon overlap) and the rotated BEV NMS built on it.

pub mod iou;
pub mod nms;
pub mod polygon;

pub use iou::{bev_intersection_area, iou_3d, rotated_bev_iou};
pub use nms::{merge_kept, nms, postprocess, NmsConfig};
