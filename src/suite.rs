//! Regression suites (`tacood test SUITE.yaml`): small scenarios with `--set`-style overrides
//! and expectations on their metrics (`AP@0.7 >= 60`, `safety.collisions == 0`, ...), each case
//! one `tacood run` process; the verdicts as a table and as JUnit XML.
//!
//! ```yaml
//! cases:
//!   - name: intersection-oracle
//!     scenario: ../intersection.yaml      # relative to the suite file
//!     set: {warmup: 15, duration: 18}
//!     expect: ["AP@0.7 == 100", "safety.collisions == 0", "realtime_factor >= 1"]
//! ```

use crate::sweep::FileError;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SuiteFile {
    cases: Vec<CaseFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CaseFile {
    name: String,
    scenario: PathBuf,
    #[serde(default)]
    set: serde_norway::Mapping,
    expect: Vec<String>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Op {
    Ge,
    Le,
    Gt,
    Lt,
    Eq,
    Ne,
}

/// `metric op value`, e.g. `AP@0.7 >= 60`.
#[derive(Debug, Clone, PartialEq)]
pub struct Expectation {
    pub text: String,
    pub metric: String,
    pub op: Op,
    pub value: f64,
}

impl Expectation {
    pub fn parse(text: &str) -> Result<Expectation, String> {
        let parts: Vec<&str> = text.split_whitespace().collect();
        let [metric, op, value] = parts[..] else {
            return Err(format!(
                "`{text}`: expected `<metric> <op> <number>`, e.g. `AP@0.7 >= 60`"
            ));
        };
        let op = match op {
            ">=" => Op::Ge,
            "<=" => Op::Le,
            ">" => Op::Gt,
            "<" => Op::Lt,
            "==" => Op::Eq,
            "!=" => Op::Ne,
            o => return Err(format!("`{text}`: unknown comparison `{o}` (>=, <=, >, <, ==, !=)")),
        };
        let value: f64 =
            value.parse().map_err(|_| format!("`{text}`: `{value}` is not a number"))?;
        Ok(Expectation { text: text.to_string(), metric: metric.to_string(), op, value })
    }

    /// Whether `measured` meets it.
    pub fn holds(&self, measured: f64) -> bool {
        match self.op {
            Op::Ge => measured >= self.value,
            Op::Le => measured <= self.value,
            Op::Gt => measured > self.value,
            Op::Lt => measured < self.value,
            Op::Eq => measured == self.value,
            Op::Ne => measured != self.value,
        }
    }
}

#[derive(Debug, Clone)]
pub struct Case {
    pub name: String,
    pub scenario: PathBuf,
    pub overrides: Vec<String>,
    pub expect: Vec<Expectation>,
}

/// Read and validate a suite: names unique and usable as folders, every scenario loads with
/// its overrides, every expectation parses; before anything runs.
pub fn load(file: &Path) -> Result<Vec<Case>, FileError> {
    let invalid = |message: String| FileError::Invalid { file: file.to_path_buf(), message };
    let (f, dir): (SuiteFile, PathBuf) = crate::sweep::read_yaml(file)?;
    let mut seen = std::collections::HashSet::new();
    let mut cases = Vec::new();
    for (i, c) in f.cases.into_iter().enumerate() {
        let at = |m: String| invalid(format!("cases[{i}] ({}): {m}", c.name));
        if c.name.is_empty()
            || !c.name.chars().all(|ch| ch.is_ascii_alphanumeric() || "-_.".contains(ch))
        {
            return Err(at("name: use letters, digits, `-`, `_`, `.`".into()));
        }
        if !seen.insert(c.name.clone()) {
            return Err(at("name: appears twice".into()));
        }
        let scenario =
            if c.scenario.is_absolute() { c.scenario.clone() } else { dir.join(&c.scenario) };
        let overrides: Vec<String> = c
            .set
            .iter()
            .map(|(k, v)| {
                let k =
                    k.as_str().ok_or_else(|| at(format!("set: key {k:?} is not a dotted key")))?;
                Ok(format!("{k}={}", crate::sweep::scalar(v)))
            })
            .collect::<Result<_, FileError>>()?;
        sim::scenario::Scenario::load(&scenario, &overrides).map_err(|e| at(e.to_string()))?;
        if c.expect.is_empty() {
            return Err(at("expect: a case needs at least one expectation".into()));
        }
        let expect = c
            .expect
            .iter()
            .map(|e| Expectation::parse(e))
            .collect::<Result<Vec<_>, _>>()
            .map_err(at)?;
        cases.push(Case { name: c.name, scenario, overrides, expect });
    }
    Ok(cases)
}

/// One expectation's verdict.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    pub expectation: String,
    /// The measured value as metrics.json has it (empty when missing).
    pub measured: String,
    pub pass: bool,
}

/// The verdicts of a case from its run's status and metrics (flattened scalars).
pub fn judge(
    case: &Case,
    status: &str,
    metrics: Option<&BTreeMap<String, String>>,
) -> Vec<Verdict> {
    case.expect
        .iter()
        .map(|e| {
            let measured = metrics.and_then(|m| m.get(&e.metric)).cloned().unwrap_or_default();
            let pass = status == "ok" && measured.parse::<f64>().is_ok_and(|v| e.holds(v));
            Verdict { expectation: e.text.clone(), measured, pass }
        })
        .collect()
}

fn xml(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// JUnit XML of a suite's results: one testcase per case, a failure per unmet expectation.
pub fn junit(suite: &str, results: &[(String, String, f64, Vec<Verdict>)]) -> String {
    let failures = results.iter().filter(|r| r.3.iter().any(|v| !v.pass)).count();
    let time: f64 = results.iter().map(|r| r.2).sum();
    let mut s = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuite name=\"{}\" tests=\"{}\" failures=\"{failures}\" time=\"{time:.3}\">\n",
        xml(suite),
        results.len()
    );
    for (name, status, secs, verdicts) in results {
        s += &format!(
            "  <testcase classname=\"{}\" name=\"{}\" time=\"{secs:.3}\">\n",
            xml(suite),
            xml(name)
        );
        for v in verdicts.iter().filter(|v| !v.pass) {
            let what =
                if v.measured.is_empty() { "missing".to_string() } else { v.measured.clone() };
            s += &format!(
                "    <failure message=\"{}\">run {status}; measured {}</failure>\n",
                xml(&format!("{} (measured {what})", v.expectation)),
                xml(&what)
            );
        }
        s += "  </testcase>\n";
    }
    s + "</testsuite>\n"
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expectations_parse_and_judge() {
        let e = Expectation::parse("AP@0.7 >= 60").unwrap();
        assert!(e.holds(60.0) && !e.holds(59.9));
        assert!(Expectation::parse("collisions == 0").unwrap().holds(0.0));
        assert!(Expectation::parse("AP@0.7 => 60").unwrap_err().contains("unknown comparison"));
        assert!(Expectation::parse("AP@0.7 >= lots").unwrap_err().contains("not a number"));
        let case = Case {
            name: "c".into(),
            scenario: "x".into(),
            overrides: vec![],
            expect: vec![e, Expectation::parse("safety.min_ttc >= 1").unwrap()],
        };
        let m: BTreeMap<String, String> = [("AP@0.7".to_string(), "72.5".to_string())].into();
        let v = judge(&case, "ok", Some(&m));
        assert!(v[0].pass && !v[1].pass && v[1].measured.is_empty());
        assert!(judge(&case, "failed", Some(&m)).iter().all(|v| !v.pass));
        let x = junit("s", &[("c".into(), "ok".into(), 1.0, v)]);
        assert!(
            x.contains("failures=\"1\"") && x.contains("safety.min_ttc &gt;= 1 (measured missing)"),
            "{x}"
        );
    }
}
