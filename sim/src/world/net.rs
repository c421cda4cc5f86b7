//! What the world needs from a SUMO network: where the roads are (lane centre lines with their
//! widths) and where the junctions are.

use std::path::Path;

#[derive(Debug, Clone, PartialEq)]
pub struct Lane {
    pub shape: Vec<[f64; 2]>,
    pub width: f64,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct RoadMap {
    pub lanes: Vec<Lane>,
    /// Centres of the non-internal junctions.
    pub junctions: Vec<[f64; 2]>,
}

#[derive(Debug, thiserror::Error)]
pub enum NetError {
    #[error("cannot read {file}: {source}")]
    Io { file: String, source: std::io::Error },
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
}

pub fn parse_shape(s: &str) -> Option<Vec<[f64; 2]>> {
    s.split_whitespace()
        .map(|p| {
            let mut c = p.split(',');
            Some([c.next()?.parse().ok()?, c.next()?.parse().ok()?])
        })
        .collect()
}

impl RoadMap {
    pub fn load(path: &Path) -> Result<RoadMap, NetError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|source| NetError::Io { file: file.clone(), source })?;
        Self::parse(&text, &file)
    }

    pub fn parse(text: &str, file: &str) -> Result<RoadMap, NetError> {
        let doc = roxmltree::Document::parse(text)
            .map_err(|e| NetError::Parse { file: file.into(), message: e.to_string() })?;
        let mut map = RoadMap::default();
        for n in doc.descendants() {
            match n.tag_name().name() {
                "edge" if n.attribute("function") != Some("internal") => {
                    for lane in n.children().filter(|c| c.has_tag_name("lane")) {
                        let shape =
                            lane.attribute("shape").and_then(parse_shape).ok_or_else(|| {
                                NetError::Parse {
                                    file: file.into(),
                                    message: format!(
                                        "lane `{}` has no valid `shape`",
                                        lane.attribute("id").unwrap_or("?")
                                    ),
                                }
                            })?;
                        let width =
                            lane.attribute("width").and_then(|w| w.parse().ok()).unwrap_or(3.2);
                        map.lanes.push(Lane { shape, width });
                    }
                }
                "junction" if n.attribute("type") != Some("internal") => {
                    if let (Some(x), Some(y)) = (n.attribute("x"), n.attribute("y")) {
                        if let (Ok(x), Ok(y)) = (x.parse(), y.parse()) {
                            map.junctions.push([x, y]);
                        }
                    }
                }
                _ => {}
            }
        }
        Ok(map)
    }
}
