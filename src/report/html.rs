//! `report.html`: one self-contained page (inline CSS, inline SVG figures, no outside
//! resources) with the summary table, the per-seed table of HV fraction and cardinality, every
//! figure and the cells, readable offline.
//!
//! A short inline script counts, once the page is laid out, the coloured marks (points, lines,
//! bands, bars) that the browser rendered inside each figure's plot panels, and writes the
//! counts into the figure's `data-marks` attribute. Colours a figure lists as context (the GDs
//! and coverage discs of a map) are not marks, so a map panel counts its path alone. The
//! report's browser test reads them back from headless Chromium: a figure whose panel shows
//! nothing is caught there. The script also counts the figure's labels that overlap one another
//! or stick out of it (`data-overlaps`, `data-outside`), measured with the browser's real font
//! metrics.

use super::plots::Figure;
use super::{
    cell_text, notes_for, present, seed_cardinality_text, seed_hv_text, seed_table, seeds_text,
    SeedTable, SEED_TABLE_NOTE, SEED_TABLE_TITLE,
};
use crate::results::{CellRecord, CellStatus, Summary};
use crate::suite::{Provenance, Suite};

/// Escapes `s` for HTML text and attribute values (quoted with `"` or `'`).
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&#39;")
}

const STYLE: &str = "
body { font-family: sans-serif; color: #222; margin: 2em auto; max-width: 1320px; padding: 0 1em; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
.meta { color: #555; margin-top: 0; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.3em 0.6em; text-align: right; }
th:first-child, td:first-child { text-align: left; }
th { background: #f3f3f3; }
tr.failed td { background: #fdecea; }
figure { margin: 2em 0; }
figure svg { max-width: 100%; height: auto; display: block; }
figcaption { margin: 0.5em 0; max-width: 70em; }
ul.notes { color: #444; font-size: 0.9em; max-width: 70em; }
";

/// Counts the coloured marks rendered inside each panel; see the module docs.
const CHECK: &str = "
(function () {
  function saturated(c) {
    if (!c || c[0] !== '#' || c.length !== 7) return false;
    var v = [1, 3, 5].map(function (i) { return parseInt(c.substr(i, 2), 16); });
    return Math.max.apply(null, v) - Math.min.apply(null, v) > 40;
  }
  document.querySelectorAll('figure[data-panels]').forEach(function (f) {
    var svg = f.querySelector('svg');
    var panels = f.getAttribute('data-panels').split(';').map(function (p) {
      return p.split(' ').map(Number);
    });
    var context = (f.getAttribute('data-context') || '').split(' ').filter(Boolean)
      .map(function (c) { return c.toUpperCase(); });
    var counts = panels.map(function () { return 0; });
    if (svg && svg.getBoundingClientRect().width > 0) {
      svg.querySelectorAll('circle, polyline, polygon, rect, path, line').forEach(function (el) {
        var col = [el.getAttribute('fill'), el.getAttribute('stroke')].filter(function (c) {
          return saturated(c) && context.indexOf(c.toUpperCase()) < 0;
        });
        if (col.length === 0) return;
        if (parseFloat(el.getAttribute('opacity') || '1') <= 0) return;
        var b = el.getBBox();
        // An area (point, bar, band) needs both sides; a line may be flat.
        var line = el.tagName === 'polyline' || el.tagName === 'line' || el.tagName === 'path';
        if (line ? !(b.width > 0 || b.height > 0) : !(b.width > 0 && b.height > 0)) return;
        var cx = b.x + b.width / 2, cy = b.y + b.height / 2;
        panels.forEach(function (p, i) {
          if (cx >= p[0] && cx <= p[2] && cy >= p[1] && cy <= p[3]) counts[i]++;
        });
      });
    }
    f.setAttribute('data-marks', counts.join(' '));
    // Labels as laid out with real font metrics: pairs that overlap, and labels that stick
    // out of the figure.
    var boxes = [];
    if (svg) {
      svg.querySelectorAll('text').forEach(function (t) {
        if (t.textContent.trim() !== '') boxes.push(t.getBoundingClientRect());
      });
    }
    var overlaps = 0, outside = 0;
    var frame = svg ? svg.getBoundingClientRect() : null;
    for (var i = 0; i < boxes.length; i++) {
      var a = boxes[i];
      if (frame && (a.left < frame.left - 0.5 || a.right > frame.right + 0.5 ||
                    a.top < frame.top - 0.5 || a.bottom > frame.bottom + 0.5)) outside++;
      for (var j = i + 1; j < boxes.length; j++) {
        var b = boxes[j];
        if (Math.min(a.right, b.right) - Math.max(a.left, b.left) > 1 &&
            Math.min(a.bottom, b.bottom) - Math.max(a.top, b.top) > 1) overlaps++;
      }
    }
    f.setAttribute('data-labels', String(boxes.length));
    f.setAttribute('data-overlaps', String(overlaps));
    f.setAttribute('data-outside', String(outside));
  });
  document.body.setAttribute('data-checked', 'yes');
})();
";

/// The whole page; `provenance` is the run's, from its `suite.resolved.yaml`.
pub fn render(
    suite: &Suite,
    provenance: Option<&Provenance>,
    summary: &Summary,
    records: &[CellRecord],
    figures: &[Figure],
) -> String {
    let mut out = String::new();
    out.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    out.push_str(&format!(
        "<title>mecbench report: {}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n",
        escape(&suite.name)
    ));
    out.push_str(&format!(
        "<h1>mecbench report: {}</h1>\n",
        escape(&suite.name)
    ));
    let ok = records
        .iter()
        .filter(|r| r.status == CellStatus::Ok)
        .count();
    let failed = records.len() - ok;
    let mut meta = format!(
        "{} methods x {} seeds; {} cells finished, {} failed",
        suite.methods.len(),
        suite.seeds.len(),
        ok,
        failed
    );
    if let Some(p) = provenance {
        if let Some(c) = &p.git_commit {
            meta.push_str(&format!("; commit {}", escape(c)));
        }
        if !p.started_utc.is_empty() {
            meta.push_str(&format!("; run started {}", escape(&p.started_utc)));
        }
    }
    out.push_str(&format!("<p class=\"meta\">{meta}</p>\n"));

    summary_table(&mut out, summary);
    if let Some(t) = seed_table(suite, records) {
        per_seed_table(&mut out, &t);
    }
    figure_section(&mut out, figures);
    cell_table(&mut out, records);
    out.push_str(&format!("<script>{CHECK}</script>\n</body>\n</html>\n"));
    out
}

/// The summary table: one row per method, one column per metric some method has.
fn summary_table(out: &mut String, summary: &Summary) {
    out.push_str("<h2>Summary</h2>\n<p>Mean ± 95% interval half-width over seeds (Student t).</p>\n<table>\n<tr><th>method</th><th>seeds</th>");
    let cols = present(summary);
    for m in &cols {
        out.push_str(&format!("<th>{}</th>", escape(m.header)));
    }
    out.push_str("</tr>\n");
    for m in &summary.methods {
        out.push_str(&format!(
            "<tr><td>{}</td><td>{}</td>",
            escape(&m.method),
            seeds_text(m)
        ));
        for met in &cols {
            out.push_str(&format!("<td>{}</td>", escape(&cell_text(m, met))));
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</table>\n");
    let notes = notes_for(&cols);
    if !notes.is_empty() {
        out.push_str("<ul class=\"notes\">\n");
        for n in notes {
            out.push_str(&format!("<li>{}</li>\n", escape(n)));
        }
        out.push_str("</ul>\n");
    }
}

/// The per-seed table: one row per method, a column pair (HV fraction, cardinality) per seed.
fn per_seed_table(out: &mut String, t: &SeedTable) {
    out.push_str(&format!(
        "<h2>{}</h2>\n<p>{}</p>\n<table class=\"per-seed\">\n<tr><th rowspan=\"2\">method</th>",
        escape(SEED_TABLE_TITLE),
        escape(SEED_TABLE_NOTE)
    ));
    for s in &t.seeds {
        out.push_str(&format!("<th colspan=\"2\">seed {s}</th>"));
    }
    out.push_str("</tr>\n<tr>");
    for _ in &t.seeds {
        out.push_str("<th>HV fraction</th><th>cardinality</th>");
    }
    out.push_str("</tr>\n");
    for (name, scores) in &t.rows {
        out.push_str(&format!("<tr><td>{}</td>", escape(name)));
        for (h, c) in scores {
            out.push_str(&format!(
                "<td>{}</td><td>{}</td>",
                seed_hv_text(*h),
                seed_cardinality_text(*c)
            ));
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</table>\n");
}

/// Every figure, inline, with its caption and the panels the render check reads.
fn figure_section(out: &mut String, figures: &[Figure]) {
    out.push_str("<h2>Figures</h2>\n");
    if figures.is_empty() {
        out.push_str("<p>No finished cell has data to plot.</p>\n");
    }
    for f in figures {
        let panels: Vec<String> = f
            .panels
            .iter()
            .map(|p| format!("{} {} {} {}", p[0], p[1], p[2], p[3]))
            .collect();
        out.push_str(&format!(
            "<figure id=\"fig-{}\" data-panels=\"{}\" data-context=\"{}\">\n<figcaption><b>{}.</b> {}</figcaption>\n",
            f.name,
            panels.join(";"),
            f.context.join(" "),
            escape(&f.title),
            escape(&f.caption)
        ));
        out.push_str(svg_body(&f.svg));
        out.push_str("\n</figure>\n");
    }
}

/// One row per cell: status, wall time, steps, front, its metrics and error.
fn cell_table(out: &mut String, records: &[CellRecord]) {
    out.push_str("<h2>Cells</h2>\n<table>\n<tr><th>method</th><th>seed</th><th>status</th><th>wall (s)</th><th>env steps</th><th>front size</th><th>non-dominated</th><th>hypervolume</th><th>HV fraction</th><th>expected utility</th><th>max utility loss</th><th>IGD</th><th>error</th></tr>\n");
    for r in records {
        let ok = r.status == CellStatus::Ok;
        out.push_str(&format!(
            "<tr{}><td>{}</td><td>{}</td><td>{}</td><td>{:.1}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            if ok { "" } else { " class=\"failed\"" },
            escape(&r.method),
            r.seed,
            if ok { "ok" } else { "failed" },
            r.wall_s,
            r.env_steps,
            r.front.len(),
            r.cardinality.map_or("-".into(), |c| c.to_string()),
            r.hypervolume.map_or("-".into(), |h| format!("{h:.4e}")),
            r.hv_fraction.map_or("-".into(), |h| format!("{h:.4}")),
            r.expected_utility.map_or("-".into(), |x| format!("{x:.4}")),
            r.max_utility_loss.map_or("-".into(), |x| format!("{x:.4}")),
            r.igd.map_or("-".into(), |x| format!("{x:.4}")),
            escape(r.error.as_deref().unwrap_or(""))
        ));
    }
    out.push_str("</table>\n");
}

/// The `<svg>` element of an SVG document (without an XML declaration, which HTML does not
/// take inline).
fn svg_body(svg: &str) -> &str {
    svg.find("<svg").map_or(svg, |i| &svg[i..])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::results::{FormatVersion, MethodSummary};

    fn page(method: &str, figures: &[Figure]) -> String {
        let suite = crate::report::test_suite(&format!(
            "name: t\nseeds: [1, 2]\nmethods:\n  - {{name: '{method}', learner: {{kind: greedy}}}}\n"
        ));
        let summary = Summary {
            format: FormatVersion::default(),
            suite: "t".into(),
            methods: vec![MethodSummary {
                method: method.into(),
                seeds_ok: 1,
                seeds_failed: 1,
                metrics: Default::default(),
                learned: None,
                seeds: Vec::new(),
                per_seed: Default::default(),
            }],
        };
        let records = vec![
            CellRecord {
                method: method.into(),
                seed: 1,
                ..Default::default()
            },
            CellRecord {
                method: method.into(),
                seed: 2,
                status: CellStatus::Failed,
                error: Some("broke <here>".into()),
                ..Default::default()
            },
        ];
        let provenance = Provenance {
            git_commit: Some("abc\"1".into()),
            started_utc: "20261216T120000Z".into(),
            ..Default::default()
        };
        render(&suite, Some(&provenance), &summary, &records, figures)
    }

    fn figure(name: &'static str) -> Figure {
        Figure {
            name,
            title: format!("Title of {name}"),
            caption: "a < b".into(),
            svg: format!("<?xml version=\"1.0\"?>\n<svg id=\"svg-{name}\"><rect/></svg>"),
            panels: vec![[1, 2, 30, 40]],
            context: vec!["#AABBCC".into()],
        }
    }

    #[test]
    fn the_page_escapes_names_and_errors() {
        let html = page("a<b&c", &[]);
        assert!(
            html.contains("<td>a&lt;b&amp;c</td><td>1 (1 failed)</td>"),
            "{html}"
        );
        assert!(!html.contains("a<b&c"));
        assert!(html.contains("<td>broke &lt;here&gt;</td>"));
        assert!(html.contains("; commit abc&quot;1; run started 20261216T120000Z"));
        assert!(html.contains("1 methods x 2 seeds; 1 cells finished, 1 failed"));
        assert!(html.contains("<p>No finished cell has data to plot.</p>"));
    }

    #[test]
    fn the_page_labels_sparsity_and_shows_the_field_metrics() {
        let mut html = page("m", &[]);
        // No front metric in the summary: no notes.
        assert!(!html.contains("<ul class=\"notes\">"));
        let suite = crate::report::test_suite(
            "name: t\nseeds: [1]\nmethods:\n  - {name: m, learner: {kind: greedy}}\n",
        );
        let record = CellRecord {
            method: "m".into(),
            seed: 1,
            sparsity: Some(0.0),
            cardinality: Some(3),
            expected_utility: Some(-0.25),
            max_utility_loss: Some(0.125),
            igd: Some(0.0625),
            ..Default::default()
        };
        let summary = super::super::summarise("t", &["m".into()], std::slice::from_ref(&record));
        html = render(&suite, None, &summary, &[record], &[]);
        assert!(
            html.contains("<th>sparsity (misleading alone)</th>"),
            "{html}"
        );
        assert!(
            html.contains("<th>IGD (vs seed&#39;s reference front)</th>"),
            "{html}"
        );
        assert!(
            html.contains("<li>sparsity (PGMORL&#39;s) is misleading on its own"),
            "{html}"
        );
        // The cells table: non-dominated members, EU, MUL and IGD of each cell.
        assert!(
            html.contains("<td>0</td><td>3</td><td>-</td><td>-</td><td>-0.2500</td><td>0.1250</td><td>0.0625</td>"),
            "{html}"
        );
    }

    #[test]
    fn the_page_is_self_contained_and_holds_each_figure_inline() {
        let html = page("m", &[figure("fronts"), figure("bars")]);
        assert!(html.starts_with("<!DOCTYPE html>\n"));
        assert!(html.ends_with("</html>\n"));
        // Nothing is fetched: no external script, stylesheet, image or link.
        for needle in ["src=", "href=", "<link", "url("] {
            assert!(!html.contains(needle), "`{needle}` in the page");
        }
        for name in ["fronts", "bars"] {
            assert!(html.contains(&format!(
                "<figure id=\"fig-{name}\" data-panels=\"1 2 30 40\" data-context=\"#AABBCC\">\n\
                 <figcaption><b>Title of {name}.</b> a &lt; b</figcaption>\n\
                 <svg id=\"svg-{name}\"><rect/></svg>\n</figure>"
            )));
        }
        // The XML declaration of an SVG document is dropped inline.
        assert!(!html.contains("<?xml"));
        assert_eq!(html.matches("<figure ").count(), 2);
    }
}
