//! What validation reads from the files a scenario names: the network's bounds (its
//! `<location convBoundary>`) and the vehicle ids its route files define.

use std::collections::BTreeSet;
use std::path::Path;

/// The network's bounds `[x0, y0, x1, y1]` (SUMO's `convBoundary`, the frame libsumo reports
/// positions in), or `None` when the file has no `<location>` (a stub network).
pub fn net_bounds(net: &Path) -> Result<Option<[f64; 4]>, String> {
    let text = read_text(net)?;
    let Some(start) = text.find("<location") else { return Ok(None) };
    let Some(len) = text[start..].find('>') else {
        return Err("its `<location` element is not closed".into());
    };
    let mut element = text[start..start + len].trim_end_matches('/').to_string();
    element.push_str("/>");
    let doc = roxmltree::Document::parse(&element)
        .map_err(|e| format!("its `<location>` element is not XML: {e}"))?;
    let Some(b) = doc.root_element().attribute("convBoundary") else { return Ok(None) };
    let v: Vec<f64> = b.split(',').filter_map(|c| c.trim().parse().ok()).collect();
    match v[..] {
        [x0, y0, x1, y1] if v.iter().all(|c| c.is_finite()) && x0 <= x1 && y0 <= y1 => {
            Ok(Some([x0, y0, x1, y1]))
        }
        _ => Err(format!("its convBoundary `{b}` is not `x0,y0,x1,y1` with x0 <= x1, y0 <= y1")),
    }
}

/// The vehicles a route file can put into the traffic: `<vehicle>` and `<trip>` ids, and the
/// `<flow>` ids (a flow's vehicles are `<flow id>.<n>`).
#[derive(Debug, Default, Clone, PartialEq)]
pub struct RouteIds {
    pub vehicles: BTreeSet<String>,
    pub flows: BTreeSet<String>,
}

impl RouteIds {
    /// Add the ids of one route file.
    pub fn read(&mut self, file: &Path) -> Result<(), String> {
        let text = read_text(file)?;
        let doc = roxmltree::Document::parse(&text).map_err(|e| format!("not XML: {e}"))?;
        for n in doc.descendants().filter(|n| n.is_element()) {
            let Some(id) = n.attribute("id") else { continue };
            match n.tag_name().name() {
                "vehicle" | "trip" => {
                    self.vehicles.insert(id.to_string());
                }
                "flow" => {
                    self.flows.insert(id.to_string());
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// Whether vehicle `id` comes from these files.
    pub fn defines(&self, id: &str) -> bool {
        self.vehicles.contains(id)
            || id.rsplit_once('.').is_some_and(|(flow, n)| {
                self.flows.contains(flow) && !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit())
            })
    }
}

fn read_text(file: &Path) -> Result<String, String> {
    let bytes = std::fs::read(file).map_err(|e| format!("cannot read {}: {e}", file.display()))?;
    String::from_utf8(bytes).map_err(|_| format!("{} is not a text (XML) file", file.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_and_route_ids_are_read() {
        let dir = tempfile::tempdir().unwrap();
        let net = dir.path().join("n.net.xml");
        std::fs::write(
            &net,
            "<net>\n  <location netOffset=\"0.00,0.00\" convBoundary=\"-200.00,-10.5,200.00,0.00\" \
             origBoundary=\"0,0,1,1\" projParameter=\"!\"/>\n</net>\n",
        )
        .unwrap();
        assert_eq!(net_bounds(&net).unwrap(), Some([-200.0, -10.5, 200.0, 0.0]));
        std::fs::write(&net, "<net/>").unwrap();
        assert_eq!(net_bounds(&net).unwrap(), None);
        std::fs::write(&net, "<net><location convBoundary=\"1,2,x\"/></net>").unwrap();
        assert!(net_bounds(&net).unwrap_err().contains("convBoundary"));

        let rou = dir.path().join("r.rou.xml");
        std::fs::write(
            &rou,
            "<routes><vehicle id=\"cav1\" depart=\"0\"><route edges=\"a\"/></vehicle>\
             <trip id=\"t\" depart=\"1\" from=\"a\" to=\"b\"/><flow id=\"f\" begin=\"0\" end=\"9\" \
             number=\"3\" from=\"a\" to=\"b\"/></routes>",
        )
        .unwrap();
        let mut ids = RouteIds::default();
        ids.read(&rou).unwrap();
        for (id, yes) in
            [("cav1", true), ("t", true), ("f.2", true), ("f", false), ("f.x", false), ("c", false)]
        {
            assert_eq!(ids.defines(id), yes, "{id}");
        }
        std::fs::write(&rou, "<routes>").unwrap();
        assert!(ids.read(&rou).unwrap_err().contains("not XML"));
    }
}
