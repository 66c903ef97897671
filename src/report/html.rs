//! `report.html`: one self-contained file (figures embedded as data URIs, no scripts, no
//! network), readable offline and at a laptop's width.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Result;
use base64::Engine as _;

use super::headlines::STUDIES;
use super::{Headline, Summary, Verdict};

/// Figures larger than this are linked, not embedded (none of ours comes close).
const MAX_EMBEDDED_FIGURE: u64 = 8 << 20;

pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// `code` and **bold** spans of one line of markdown, escaped.
fn inline(s: &str) -> String {
    let mut out = String::new();
    for (i, part) in escape(s).split('`').enumerate() {
        if i % 2 == 1 {
            let _ = write!(out, "<code>{part}</code>");
        } else {
            for (j, p) in part.split("**").enumerate() {
                if j % 2 == 1 {
                    let _ = write!(out, "<b>{p}</b>");
                } else {
                    out += p;
                }
            }
        }
    }
    out
}

/// The markdown our studies write (headings, pipe tables, paragraphs) as HTML.
pub fn markdown(md: &str) -> String {
    let mut out = String::new();
    let mut in_table = false;
    let mut para = String::new();
    let flush = |para: &mut String, out: &mut String| {
        if !para.trim().is_empty() {
            let _ = writeln!(out, "<p>{}</p>", inline(para.trim()));
        }
        para.clear();
    };
    for line in md.lines() {
        let t = line.trim();
        if t.starts_with('|') {
            flush(&mut para, &mut out);
            let cells: Vec<&str> = t.trim_matches('|').split('|').map(str::trim).collect();
            if cells.iter().all(|c| !c.is_empty() && c.chars().all(|ch| ch == '-' || ch == ':')) {
                continue;
            }
            let tag = if in_table { "td" } else { "th" };
            if !in_table {
                out += "<div class=\"scroll\"><table>\n";
                in_table = true;
            }
            out += "<tr>";
            for c in cells {
                let _ = write!(out, "<{tag}>{}</{tag}>", inline(c));
            }
            out += "</tr>\n";
            continue;
        }
        if in_table {
            out += "</table></div>\n";
            in_table = false;
        }
        if let Some(h) = t.strip_prefix('#') {
            flush(&mut para, &mut out);
            let _ = writeln!(out, "<h4>{}</h4>", inline(h.trim_start_matches('#').trim()));
        } else if t.is_empty() {
            flush(&mut para, &mut out);
        } else {
            para += t;
            para.push(' ');
        }
    }
    if in_table {
        out += "</table></div>\n";
    }
    flush(&mut para, &mut out);
    out
}

fn verdict_badge(v: Verdict) -> String {
    let class = match v {
        Verdict::Reproduces => "ok",
        Verdict::Differs => "warn",
        Verdict::DoesNotReproduce => "bad",
        Verdict::NotComparable | Verdict::NoPaperNumber => "none",
    };
    format!("<span class=\"v {class}\">{}</span>", v.label())
}

fn headline_table(rows: &[&Headline]) -> String {
    let mut out = String::from(
        "<div class=\"scroll\"><table>\n<tr><th>headline</th><th>paper</th><th>ours (95% interval)</th><th>verdict</th><th>key</th></tr>\n",
    );
    for h in rows {
        let paper = h
            .paper
            .map_or(String::from("-"), |p| format!("{} <small>({})</small>", escape(&h.show_paper()), p.section));
        let _ = writeln!(
            out,
            "<tr><td>{}</td><td>{paper}</td><td><b>{}</b></td><td>{}</td><td><code>{}</code></td></tr>",
            escape(&h.what),
            escape(&h.show_ours()),
            verdict_badge(h.verdict),
            escape(&h.key)
        );
    }
    out + "</table></div>\n"
}

const STYLE: &str = "body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,sans-serif;margin:0 auto;max-width:1100px;padding:0 16px 48px;color:#1b1b1b;line-height:1.45}
h1{margin-top:24px}h2{border-top:2px solid #ddd;padding-top:18px;margin-top:36px}
table{border-collapse:collapse;font-size:14px;margin:8px 0}td,th{border:1px solid #ccc;padding:4px 8px;text-align:left;vertical-align:top}
th{background:#f3f3f3}.scroll{overflow-x:auto}code{font-size:12px;color:#444}
figure{margin:16px 0}figure img{max-width:100%;height:auto;border:1px solid #ddd}figcaption{font-size:13px;color:#555}
.v{padding:1px 6px;border-radius:4px;font-size:13px;white-space:nowrap}.ok{background:#d7f2d7}.warn{background:#fbeec2}.bad{background:#f7d0d0}.none{background:#e8e8e8}
.quick{background:#fff3cd;border:1px solid #e0c060;padding:8px 12px;border-radius:4px}
nav a{margin-right:10px;white-space:nowrap}details{margin:8px 0}summary{cursor:pointer}";

/// The HTML of the whole report (writes nothing).
pub fn render(summary: &Summary, all: &[Headline], records: &Path) -> Result<String> {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>AUREOLE-R reproduction report</title><style>{STYLE}</style></head><body>\n<h1>AUREOLE-R: reproduction report</h1>"
    );
    let _ = writeln!(
        out,
        "<p>Every number below is read from the study records in <code>{}</code> (the file is named beside each figure; <code>summary.json</code> holds every headline under its key). The paper's numbers are those it prints. Verdicts follow fixed rules (<code>src/report/mod.rs</code>, <code>judge</code>): an exact quantity reproduces when it matches the paper's printed digits; an estimate reproduces when the 95% intervals overlap, <i>differs</i> when only the direction agrees, and does not reproduce otherwise. Our generator and machine differ from the paper's (PROTOCOL §7): compare signs and sizes, not digits.</p>",
        escape(&summary.records)
    );
    let quick: Vec<&String> = summary.runs.iter().filter(|(_, r)| r.quick).map(|(d, _)| d).collect();
    if !quick.is_empty() {
        let _ = writeln!(
            out,
            "<p class=\"quick\"><b>Quick run.</b> These studies ran reduced (fewer scenes, replicates or budgets; shipped heads reused): {}. Their numbers are a first look, not the protocol's.</p>",
            escape(&quick.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", "))
        );
    }
    out += "<p>";
    for (v, n) in &summary.verdict_counts {
        let _ = write!(out, "{}: <b>{n}</b> &nbsp; ", escape(&v.replace('_', " ")));
    }
    out += "</p>\n<nav>";
    // Only the studies these records hold get a link and a section; the others are listed.
    let present: Vec<_> = STUDIES.iter().filter(|st| all.iter().any(|h| h.study == st.dir)).collect();
    for st in &present {
        let _ = write!(out, "<a href=\"#{0}\">{0}</a>", st.dir);
    }
    out += "</nav>\n";
    if !summary.studies_not_run.is_empty() {
        let _ = writeln!(out, "<p>Not run in these records: {}.</p>", escape(&summary.studies_not_run.join(", ")));
    }
    for st in present {
        // In the order the studies write them (summary.json sorts by key).
        let rows: Vec<&Headline> = all.iter().filter(|h| h.study == st.dir).collect();
        let _ = writeln!(out, "<h2 id=\"{}\">{}</h2>", st.dir, escape(st.title));
        if let Some(r) = summary.runs.get(st.dir) {
            let class = if r.quick { " class=\"quick\"" } else { "" };
            let _ = writeln!(out, "<p{class}>{}</p>", escape(&r.description));
        }
        let compared: Vec<&Headline> = rows.iter().copied().filter(|h| h.paper.is_some()).collect();
        if compared.is_empty() {
            out += "<p>The paper prints no number for this study; ours are below.</p>\n";
        } else {
            out += &headline_table(&compared);
        }
        let rest: Vec<&Headline> = rows.iter().copied().filter(|h| h.paper.is_none()).collect();
        if !rest.is_empty() {
            let _ = writeln!(
                out,
                "<details><summary>all our headline numbers ({})</summary>\n{}</details>",
                rest.len(),
                headline_table(&rest)
            );
        }
        let dir = records.join(st.dir);
        let mut figures: Vec<_> = std::fs::read_dir(&dir)?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "png"))
            .collect();
        figures.sort();
        for f in figures {
            let name = f.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            let len = std::fs::metadata(&f)?.len();
            if len > MAX_EMBEDDED_FIGURE {
                let _ = writeln!(
                    out,
                    "<p>Figure <code>{}/{}</code> ({len} bytes) is too large to embed.</p>",
                    st.dir,
                    escape(&name)
                );
                continue;
            }
            let bytes = datagen::tensorfile::read_bounded(&f, MAX_EMBEDDED_FIGURE)?;
            let b64 = base64::engine::general_purpose::STANDARD.encode(bytes);
            let _ = writeln!(
                out,
                "<figure><img alt=\"{0}/{1}\" src=\"data:image/png;base64,{b64}\"><figcaption><code>{0}/{1}</code></figcaption></figure>",
                st.dir,
                escape(&name)
            );
        }
        let table = dir.join("table.md");
        if table.exists() {
            let md = String::from_utf8_lossy(&datagen::tensorfile::read_bounded(&table, 1 << 24)?).into_owned();
            let _ = writeln!(
                out,
                "<details><summary>the study's own tables (<code>{}/table.md</code>)</summary>\n{}</details>",
                st.dir,
                markdown(&md)
            );
        }
    }
    out += "</body></html>\n";
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markdown_tables_and_escapes() {
        let html = markdown("# T\n\n| a | b |\n|---|---|\n| <x> | **y** |\n\nsome `code` here\n");
        assert!(html.contains("<h4>T</h4>"));
        assert!(html.contains("<th>a</th><th>b</th>"));
        assert!(html.contains("<td>&lt;x&gt;</td><td><b>y</b></td>"));
        assert!(html.contains("<p>some <code>code</code> here</p>"));
        assert!(!html.contains("---"));
    }
}
