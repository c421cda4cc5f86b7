//! StreamLTS (streamlts.md): the parts of the fully sparse, query-based TA-COOD model that are
//! built so far.
//!
//! - `time_table`: per-query timestamps from an azimuth table of the observing agent's points.

pub mod time_table;
