//! The report of a set of study records: headline numbers read from a records directory (the
//! layout `studies/` and `aureole reproduce --out DIR` share: one subdirectory per study), each
//! beside the paper's number with a verdict computed by [`judge`]; `summary.json`; a
//! self-contained `report.html`; and the generated blocks of docs/RESULTS.md.
//!
//! Invariants: every number shown comes from a file under the records directory or from
//! [`paper::PAPER`]; a study whose directory is absent is reported as not run, one whose files
//! are malformed is an error naming the file; the verdict rules are the code of [`judge`].

pub mod headlines;
pub mod html;
pub mod paper;
pub mod results_md;

use std::collections::BTreeMap;

use serde::Serialize;

/// A point estimate with its 95% interval where the study computes one.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Interval {
    pub point: f64,
    pub lo: Option<f64>,
    pub hi: Option<f64>,
}

impl Interval {
    pub fn point(point: f64) -> Self {
        Interval { point, lo: None, hi: None }
    }
    pub fn with_ci(point: f64, lo: f64, hi: f64) -> Self {
        Interval { point, lo: Some(lo), hi: Some(hi) }
    }
    fn ci(&self) -> Option<(f64, f64)> {
        Some((self.lo?, self.hi?))
    }
}

/// How a number is shown (and so to how many digits a match is judged).
#[derive(Clone, Copy, Debug, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case", tag = "kind", content = "digits")]
pub enum Format {
    /// A fraction shown as a percentage with this many decimals (0.5474 -> "54.74%").
    Percent(u8),
    /// Fixed decimals.
    Fixed(u8),
    /// Scientific notation with this many decimals.
    Sci(u8),
    /// An integer count with thousands separators.
    Count,
    /// A ratio shown as "9.5x", with this many decimals.
    Times(u8),
}

impl Format {
    pub fn show(self, v: f64) -> String {
        match self {
            Format::Percent(d) => format!("{:.*}%", d as usize, 100.0 * v),
            Format::Fixed(d) => format!("{:.*}", d as usize, v),
            Format::Sci(d) => format!("{:.*e}", d as usize, v),
            Format::Count => thousands(v.round() as i64),
            Format::Times(d) => format!("{:.*}x", d as usize, v),
        }
    }
    /// Shown without the unit sign, as interval bounds are printed ("[52.07, 56.55]").
    pub fn bare(self, v: f64) -> String {
        match self {
            Format::Percent(d) => format!("{:.*}", d as usize, 100.0 * v),
            Format::Times(d) => format!("{:.*}", d as usize, v),
            f => f.show(v),
        }
    }
    /// The value of a number printed in this format's display units (percent: "59.36" -> 0.5936).
    fn value_of_display(self, v: f64) -> f64 {
        if let Format::Percent(_) = self { v / 100.0 } else { v }
    }
}

/// 1234567 -> "1,234,567".
pub fn thousands(v: i64) -> String {
    let digits = v.unsigned_abs().to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    if v < 0 { format!("-{out}") } else { out }
}

/// Whether a quantity is deterministic (judged to the paper's printed digits) or an estimate
/// (judged by intervals).
#[derive(Clone, Copy, Debug, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Nature {
    Exact,
    Estimate,
    /// The paper prints the outcome of a model it does not print (E4, E6): shown side by side,
    /// not judged.
    OwnModel,
}

/// The verdict of one headline against the paper.
#[derive(Clone, Copy, Debug, Serialize, PartialEq, Eq, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    Reproduces,
    /// The direction reproduces (same sign, resolved), the size does not.
    Differs,
    DoesNotReproduce,
    /// The paper's number comes from a model it does not print.
    NotComparable,
    /// Ours only (the paper does not report it).
    NoPaperNumber,
}

impl Verdict {
    pub fn label(self) -> &'static str {
        match self {
            Verdict::Reproduces => "reproduces",
            Verdict::Differs => "differs",
            Verdict::DoesNotReproduce => "does not reproduce",
            Verdict::NotComparable => "not comparable",
            Verdict::NoPaperNumber => "ours only",
        }
    }
}

/// The paper's number in value units (fractions, not percent).
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Paper {
    pub value: Interval,
    /// Half a unit in the last printed digit, in value units: the tolerance of an exact match.
    pub half_ulp: f64,
    pub section: &'static str,
}

/// Relative tolerance of an estimate matched without intervals on either side.
pub const ESTIMATE_RELATIVE_TOLERANCE: f64 = 0.10;

/// The verdict rules.
///
/// - No paper number: ours only. An `OwnModel` quantity: not comparable.
/// - `Exact`: reproduces iff ours is within half a unit of the paper's last printed digit
///   (plus 1e-12 for the rounding of the comparison itself); otherwise does not reproduce.
/// - `Estimate`: reproduces iff the two 95% intervals overlap (if only one side has an interval,
///   iff it contains the other's point; if neither has, iff they agree within
///   [`ESTIMATE_RELATIVE_TOLERANCE`]). Otherwise *differs* when both points have the same sign
///   and our interval (if any) excludes zero; else does not reproduce.
pub fn judge(nature: Nature, ours: Interval, paper: Option<Paper>) -> Verdict {
    let Some(p) = paper else { return Verdict::NoPaperNumber };
    match nature {
        Nature::OwnModel => Verdict::NotComparable,
        Nature::Exact => {
            if (ours.point - p.value.point).abs() <= p.half_ulp + 1e-12 {
                Verdict::Reproduces
            } else {
                Verdict::DoesNotReproduce
            }
        }
        Nature::Estimate => {
            let contains = |(lo, hi): (f64, f64), x: f64| lo <= x && x <= hi;
            let agree = match (ours.ci(), p.value.ci()) {
                (Some((a, b)), Some((c, d))) => a <= d && c <= b,
                (Some(o), None) => contains(o, p.value.point),
                (None, Some(q)) => contains(q, ours.point),
                (None, None) => (ours.point - p.value.point).abs() <= ESTIMATE_RELATIVE_TOLERANCE * p.value.point.abs(),
            };
            let resolved = ours.ci().is_none_or(|(lo, hi)| lo > 0.0 || hi < 0.0);
            if agree {
                Verdict::Reproduces
            } else if resolved && ours.point.signum() == p.value.point.signum() && ours.point != 0.0 {
                Verdict::Differs
            } else {
                Verdict::DoesNotReproduce
            }
        }
    }
}

/// One headline number of one study directory.
#[derive(Clone, Debug, Serialize)]
pub struct Headline {
    /// Stable key: `<study directory>.<metric>`.
    pub key: String,
    /// The study directory (`e8`, `e8-paper-prior`, …).
    pub study: String,
    pub what: String,
    pub format: Format,
    pub nature: Nature,
    pub ours: Interval,
    pub paper: Option<Paper>,
    pub verdict: Verdict,
    /// The file the number is read from, relative to the records directory.
    pub source: String,
}

impl Headline {
    /// The metric part of the key (`world_cv_vs_screen_cv.revisit`).
    pub fn metric(&self) -> &str {
        &self.key[self.study.len() + 1..]
    }
    pub fn show_ours(&self) -> String {
        show(self.format, &self.ours)
    }
    pub fn show_paper(&self) -> String {
        self.paper.map_or_else(String::new, |p| show(self.format, &p.value))
    }
}

/// "54.74% [52.07, 56.55]" or "54.74%".
pub fn show(f: Format, v: &Interval) -> String {
    match v.ci() {
        Some((lo, hi)) => format!("{} [{}, {}]", f.show(v.point), f.bare(lo), f.bare(hi)),
        None => f.show(v.point),
    }
}

/// The family whose paper numbers a study directory compares with (`e8-paper-prior` -> `e8`);
/// `None` for our own variants the paper does not run (the panning E1/E2).
pub fn family(study: &str) -> Option<&str> {
    if study.ends_with("-pan") {
        return None;
    }
    Some(study.strip_suffix("-paper-prior").unwrap_or(study))
}

/// The paper's number for a headline, in value units.
fn paper_for(study: &str, metric: &str, format: Format) -> Option<Paper> {
    let p = paper::lookup(&format!("{}.{metric}", family(study)?))?;
    let parse = |s: &str| format.value_of_display(s.parse::<f64>().expect("paper numbers parse (tested)"));
    let decimals = p.point.split_once('.').map_or(0, |(_, d)| d.len());
    let half_ulp = format.value_of_display(0.5 * 10f64.powi(-(decimals as i32)));
    let value = match p.ci {
        Some((lo, hi)) => Interval::with_ci(parse(p.point), parse(lo), parse(hi)),
        None => Interval::point(parse(p.point)),
    };
    Some(Paper { value, half_ulp, section: p.section })
}

/// What a study run was: the whole protocol or `--quick`'s reduced version.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq, Eq)]
pub struct RunInfo {
    pub quick: bool,
    /// Free text: what `--quick` reduced, or the command.
    pub description: String,
}

/// Everything the report shows, in study order.
#[derive(Serialize)]
pub struct Summary {
    pub schema_version: u32,
    /// Records directory the numbers were read from.
    pub records: String,
    /// Per study directory: how it was run (absent: the shipped records, full protocol).
    pub runs: BTreeMap<String, RunInfo>,
    pub studies_not_run: Vec<String>,
    pub verdict_counts: BTreeMap<String, usize>,
    pub headlines: BTreeMap<String, Headline>,
}

impl Summary {
    pub fn new(
        records: &std::path::Path,
        all: &[Headline],
        not_run: Vec<String>,
        runs: BTreeMap<String, RunInfo>,
    ) -> Self {
        let mut verdict_counts = BTreeMap::new();
        for h in all {
            *verdict_counts.entry(h.verdict.label().replace(' ', "_")).or_insert(0) += 1;
        }
        Summary {
            schema_version: 1,
            records: records.display().to_string(),
            runs,
            studies_not_run: not_run,
            verdict_counts,
            headlines: all.iter().map(|h| (h.key.clone(), h.clone())).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper(point: f64, ci: Option<(f64, f64)>) -> Option<Paper> {
        let value = ci.map_or(Interval::point(point), |(lo, hi)| Interval::with_ci(point, lo, hi));
        Some(Paper { value, half_ulp: 5e-5, section: "" })
    }

    #[test]
    fn verdict_rules() {
        use Verdict::*;
        let est = |o: Interval, p| judge(Nature::Estimate, o, p);
        // Overlapping intervals.
        assert_eq!(est(Interval::with_ci(0.547, 0.521, 0.566), paper(0.594, Some((0.527, 0.631)))), Reproduces);
        // Same sign, resolved, disjoint: differs.
        assert_eq!(est(Interval::with_ci(-3.7, -4.2, -3.2), paper(-0.79, Some((-0.86, -0.70)))), Differs);
        // Ours unresolved, paper resolved and disjoint: does not reproduce.
        assert_eq!(est(Interval::with_ci(0.016, -0.005, 0.047), paper(-0.33, Some((-0.40, -0.25)))), DoesNotReproduce);
        // Opposite signs.
        assert_eq!(
            est(Interval::with_ci(0.04, 0.013, 0.11), paper(-0.0015, Some((-0.0043, 0.0008)))),
            DoesNotReproduce
        );
        // No intervals: relative tolerance.
        assert_eq!(est(Interval::point(0.7580), paper(0.7685, None)), Reproduces);
        assert_eq!(est(Interval::point(0.28), paper(0.21, None)), Differs);
        // Exact: printed digits.
        assert_eq!(judge(Nature::Exact, Interval::point(0.53604), paper(0.5360, None)), Reproduces);
        assert_eq!(judge(Nature::Exact, Interval::point(0.53606), paper(0.5360, None)), DoesNotReproduce);
        assert_eq!(judge(Nature::OwnModel, Interval::point(1.0), paper(1.2, None)), NotComparable);
        assert_eq!(judge(Nature::Exact, Interval::point(1.0), None), NoPaperNumber);
    }

    #[test]
    fn formats() {
        assert_eq!(Format::Percent(2).show(0.547439), "54.74%");
        assert_eq!(Format::Count.show(1378054.0), "1,378,054");
        assert_eq!(Format::Times(1).show(9.47), "9.5x");
        assert_eq!(show(Format::Percent(2), &Interval::with_ci(0.5474, 0.5207, 0.5655)), "54.74% [52.07, 56.55]");
        assert_eq!(thousands(-1234), "-1,234");
    }

    #[test]
    fn paper_numbers_in_value_units() {
        let p = paper_for("e8-paper-prior", "world_cv_vs_screen_cv.revisit", Format::Percent(2)).unwrap();
        assert!((p.value.point - 0.5936).abs() < 1e-12 && (p.half_ulp - 5e-5).abs() < 1e-15);
        assert!(paper_for("e1-pan", "world_vs_screen.first_return", Format::Percent(2)).is_none());
    }
}
