//! Detection heads and what they are trained with.
//!
//! - `box_coding`: the one box coding (box + velocity relative to a query centre).
//! - `targets`: classification (centre-peaked heat or footprint) / regression targets at BEV
//!   query centres.
//! - `heat_loss`, `focal_loss`, `smooth_l1`: the losses.
//! - `center_head`: the center-based head (cls logit + box code per cell) and its loss.

pub mod box_coding;
pub mod center_head;
pub mod focal_loss;
pub mod heat_loss;
pub mod smooth_l1;
pub mod targets;
