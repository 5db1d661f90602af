//! `report.html`: one page (inline CSS and SVG, no scripts, no network) with the per-object table,
//! success bars with their Wilson intervals, failure reasons stacked per object, segmentation IoU
//! against grasp outcome per episode, and each failed episode's thumbnail — a PNG the run directory
//! keeps beside the page ([`crate::output::thumbnail`]) — with its verdict and how to open it. Written by hand: the page is small and a templating or
//! plotting crate would pull in more than it saves.

use std::fmt::Write;

use super::{escape_xml as esc, Report};
use crate::episode::EpisodeRecord;

/// A colour per failure reason (fixed, so pages compare at a glance).
fn colour(reason: &str) -> &'static str {
    match reason {
        "no_part_points" => "#8c564b",
        "segmenter_fault" => "#e377c2",
        "no_grasp" => "#ff7f0e",
        "unreachable" => "#9467bd",
        "collision" => "#d62728",
        "slipped" => "#1f77b4",
        "pivoted" => "#aec7e8",
        "wrong_part" => "#bcbd22",
        "sim_fault" => "#7f7f7f",
        "false_grasp" => "#393b79",
        _ => "#17becf",
    }
}

const ROW: f64 = 26.0;
const LABEL: f64 = 230.0;
const PLOT: f64 = 420.0;

fn success_bars(report: &Report) -> String {
    let h = ROW * report.objects.len() as f64 + 40.0;
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{h}\" role=\"img\" aria-label=\"success per object\">",
        LABEL + PLOT + 60.0
    );
    for (i, o) in report.objects.iter().enumerate() {
        let y = 10.0 + ROW * i as f64;
        let rate = o.success_rate();
        let (lo, hi) = o.success_interval;
        let _ = write!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{} · {}</text>\
             <rect x=\"{LABEL}\" y=\"{y}\" width=\"{:.1}\" height=\"16\" fill=\"#4c9a2a\"/>\
             <line x1=\"{:.1}\" x2=\"{:.1}\" y1=\"{}\" y2=\"{}\" stroke=\"#222\" stroke-width=\"2\"/>\
             <text x=\"{:.1}\" y=\"{}\">{:.0} %</text>",
            LABEL - 8.0,
            y + 13.0,
            esc(&o.object),
            esc(&o.robot_label()),
            PLOT * rate,
            LABEL + PLOT * lo,
            LABEL + PLOT * hi,
            y + 8.0,
            y + 8.0,
            LABEL + PLOT + 8.0,
            y + 13.0,
            100.0 * rate
        );
    }
    let axis = 10.0 + ROW * report.objects.len() as f64 + 4.0;
    for t in [0.0, 0.5, 1.0] {
        let _ = write!(
            s,
            "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" class=\"axis\">{:.0} %</text>",
            LABEL + PLOT * t,
            axis + 14.0,
            100.0 * t
        );
    }
    s.push_str("</svg>");
    s
}

fn failure_stacks(report: &Report) -> String {
    let h = ROW * report.objects.len() as f64 + 50.0;
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{h}\" role=\"img\" aria-label=\"failure reasons per object\">",
        LABEL + PLOT + 60.0
    );
    let mut reasons: Vec<&String> = report
        .objects
        .iter()
        .flat_map(|o| o.failures.keys())
        .collect();
    reasons.sort();
    reasons.dedup();
    for (i, o) in report.objects.iter().enumerate() {
        let y = 10.0 + ROW * i as f64;
        let _ = write!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{} · {}</text>",
            LABEL - 8.0,
            y + 13.0,
            esc(&o.object),
            esc(&o.robot_label())
        );
        let mut x = LABEL;
        let n = o.episodes.max(1) as f64;
        let ok = PLOT * o.successes as f64 / n;
        let _ = write!(
            s,
            "<rect x=\"{x:.1}\" y=\"{y}\" width=\"{ok:.1}\" height=\"16\" fill=\"#4c9a2a\"><title>success: {}</title></rect>",
            o.successes
        );
        x += ok;
        for (reason, count) in &o.failures {
            let w = PLOT * *count as f64 / n;
            let _ = write!(
                s,
                "<rect x=\"{x:.1}\" y=\"{y}\" width=\"{w:.1}\" height=\"16\" fill=\"{}\"><title>{}: {count}</title></rect>",
                colour(reason),
                esc(reason)
            );
            x += w;
        }
    }
    let legend_y = 10.0 + ROW * report.objects.len() as f64 + 14.0;
    let mut x = LABEL;
    for reason in std::iter::once(&"success".to_string()).chain(reasons.iter().copied()) {
        let fill = if reason == "success" {
            "#4c9a2a"
        } else {
            colour(reason)
        };
        let _ = write!(
            s,
            "<rect x=\"{x:.1}\" y=\"{legend_y}\" width=\"12\" height=\"12\" fill=\"{fill}\"/>\
             <text x=\"{:.1}\" y=\"{:.1}\" class=\"axis\">{}</text>",
            x + 16.0,
            legend_y + 11.0,
            esc(reason)
        );
        x += 22.0 + 7.5 * reason.len() as f64;
    }
    s.push_str("</svg>");
    s
}

fn iou_vs_success(records: &[EpisodeRecord]) -> String {
    let (w, h, left, top) = (LABEL + PLOT, 180.0, 80.0, 20.0);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{}\" role=\"img\" aria-label=\"segmentation IoU vs grasp outcome\">",
        w + 20.0,
        h + 50.0
    );
    let plot_w = w - left;
    for (label, y) in [("success", top + 20.0), ("failure", top + h - 40.0)] {
        let _ = write!(
            s,
            "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{label}</text>\
             <line x1=\"{left}\" x2=\"{w}\" y1=\"{y}\" y2=\"{y}\" stroke=\"#ddd\"/>",
            left - 8.0,
            y + 4.0
        );
    }
    for (i, r) in records.iter().enumerate() {
        let Some(iou) = r.seg_iou else { continue };
        // Deterministic jitter from the episode's position, so overlapping points stay visible.
        let jitter = ((i * 37) % 17) as f64 - 8.0;
        let y = if r.success {
            top + 20.0
        } else {
            top + h - 40.0
        } + jitter;
        let fill = if r.success {
            "#4c9a2a"
        } else {
            r.failure.map_or("#17becf", |f| colour(f.as_str()))
        };
        let _ = write!(
            s,
            "<circle cx=\"{:.1}\" cy=\"{y:.1}\" r=\"4\" fill=\"{fill}\" fill-opacity=\"0.8\"><title>{}: IoU {iou:.3}</title></circle>",
            left + plot_w * iou.clamp(0.0, 1.0),
            esc(&r.episode_id)
        );
    }
    for t in [0.0, 0.25, 0.5, 0.75, 1.0] {
        let _ = write!(
            s,
            "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" class=\"axis\">{t}</text>",
            left + plot_w * t,
            top + h
        );
    }
    let _ = write!(
        s,
        "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" class=\"axis\">segmentation IoU</text></svg>",
        left + plot_w / 2.0,
        top + h + 20.0
    );
    s
}

/// The files a run directory holds for its episodes, relative to the directory (where report.html is):
/// thumbnails (`thumbnails/<id>.png`) and Rerun recordings (`failures/` or `recordings/<id>.rrd`).
#[derive(Debug, Clone, Default)]
pub struct EpisodeMedia {
    pub thumbnails: std::collections::BTreeSet<String>,
    pub recordings: std::collections::BTreeMap<String, String>,
    /// The run directory as the commands shown should name it.
    pub run_dir: String,
}

impl EpisodeMedia {
    /// What `dir` holds for `records`' episodes.
    pub fn find(dir: &std::path::Path, records: &[EpisodeRecord]) -> Self {
        let mut media = EpisodeMedia {
            run_dir: dir.display().to_string(),
            ..Default::default()
        };
        for r in records {
            let id = &r.episode_id;
            let thumb = format!("{}/{id}.png", crate::output::thumbnail::DIR);
            if dir.join(&thumb).is_file() {
                media.thumbnails.insert(id.clone());
            }
            if let Some(rrd) = ["failures", "recordings"]
                .iter()
                .map(|sub| format!("{sub}/{id}.rrd"))
                .find(|rrd| dir.join(rrd).is_file())
            {
                media.recordings.insert(id.clone(), rrd);
            }
        }
        media
    }
}

/// Each failed episode as a figure: its thumbnail (when the run kept one), its verdict and detail, and
/// the commands that open its recording or replay it; then the succeeded episodes that have a
/// thumbnail (`--thumbnails all`), the same way.
fn episode_figures(records: &[EpisodeRecord], media: &EpisodeMedia) -> String {
    let failed: Vec<&EpisodeRecord> = records.iter().filter(|r| !r.success).collect();
    let succeeded: Vec<&EpisodeRecord> = records
        .iter()
        .filter(|r| r.success && media.thumbnails.contains(&r.episode_id))
        .collect();
    let mut s = String::new();
    if !failed.is_empty() || !succeeded.is_empty() {
        s.push_str(
            "<p>Thumbnails: the wrist depth (grey; dark blue where the camera measured nothing) with \
             the mask and the true part: <span style=\"color:#b8960a\">■</span> masked and on the part, \
             <span style=\"color:#e63c3c\">■</span> masked off the part, \
             <span style=\"color:#3cc85a\">■</span> part points the mask missed; the executed grasp's TCP \
             (a hand's palm) as a cyan cross, its closing axis as a cyan bar, its approach as a white line.</p>",
        );
    }
    for (title, group) in [
        ("Failed episodes", failed),
        ("Succeeded episodes", succeeded),
    ] {
        if group.is_empty() {
            continue;
        }
        let _ = write!(
            s,
            "<h2>{title} ({})</h2><div class=\"thumbs\">",
            group.len()
        );
        for r in group {
            s.push_str(&figure(r, media));
        }
        s.push_str("</div>");
    }
    s
}

/// One episode's figure: thumbnail, verdict, and how to open it.
fn figure(r: &EpisodeRecord, media: &EpisodeMedia) -> String {
    let id = esc(&r.episode_id);
    let verdict = match r.failure {
        Some(f) => format!(
            "{}: {}",
            f.as_str(),
            esc(r.failure_detail.as_deref().unwrap_or("-"))
        ),
        None => "success".to_string(),
    };
    let image = if media.thumbnails.contains(&r.episode_id) {
        format!(
            "<img src=\"{}/{id}.png\" width=\"424\" height=\"240\" alt=\"{id}\" loading=\"lazy\">",
            crate::output::thumbnail::DIR
        )
    } else {
        "<div class=\"nothumb\">no capture</div>".to_string()
    };
    let run = if media.run_dir.is_empty() {
        "RUN_DIR".to_string()
    } else {
        esc(&media.run_dir)
    };
    let open = match media.recordings.get(&r.episode_id) {
        Some(rrd) => format!("rerun {run}/{}", esc(rrd)),
        None => format!("partgrasp replay {run} {id} --record"),
    };
    format!(
        "<figure>{image}<figcaption><b>{id}</b><br>{verdict}<br>seg IoU {}<br><code>{open}</code>\
         </figcaption></figure>",
        r.seg_iou.map_or("-".into(), |v| format!("{v:.3}")),
    )
}

/// The whole page.
pub fn page(report: &Report, records: &[EpisodeRecord], media: &EpisodeMedia) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <title>partgrasp report: {0}</title><style>\
         body{{font:14px/1.4 system-ui,sans-serif;margin:2em;color:#222;max-width:1000px}}\
         table{{border-collapse:collapse;margin:1em 0}}td,th{{border:1px solid #ccc;padding:3px 8px;text-align:right;white-space:nowrap}}\
         td:first-child,td:nth-child(2),td:nth-child(3),th{{text-align:left}}\
         svg text{{font:12px system-ui,sans-serif}}svg .axis{{fill:#666}}h2{{margin-top:1.5em}}\
         .headline{{font-size:16px;font-weight:600}}\
         .thumbs{{display:flex;flex-wrap:wrap;gap:12px}}figure{{margin:0;width:424px;font-size:12px}}\
         figure img{{display:block;border:1px solid #ccc}}figcaption{{overflow-wrap:anywhere}}\
         .nothumb{{width:424px;height:60px;background:#eee;color:#888;text-align:center;line-height:60px}}\
         </style></head><body>\
         <h1>partgrasp report: {0}</h1><p class=\"headline\">{1}</p>\
         <p>{2}</p>",
        esc(&report.scenario),
        esc(&report.headline),
        esc(&report.outcome_line())
    );
    for line in report.not_run_lines() {
        let _ = write!(s, "<p><b>{}</b></p>", esc(&line));
    }
    if report.robots.len() > 1 {
        s.push_str(
            "<table><tr><th>robot</th><th>episodes</th><th>success</th><th>95 % interval</th>\
             <th>seg IoU</th><th>seg acc@0.5</th><th>faults</th></tr>",
        );
        for r in &report.robots {
            let _ = write!(
                s,
                "<tr><td>{}</td><td>{}</td><td>{}</td></tr>",
                esc(&r.robot),
                r.episodes,
                r.cells().join("</td><td>")
            );
        }
        s.push_str("</table>");
    }
    s.push_str(
        "<table><tr><th>object</th><th>part</th><th>robot</th><th>episodes</th><th>success</th>\
         <th>95 % interval</th><th>seg IoU</th><th>seg acc@0.5</th><th>faults</th><th>failures</th></tr>",
    );
    for o in &report.objects {
        let _ = write!(
            s,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            esc(&o.object),
            esc(&o.part),
            esc(&o.robot_label()),
            o.episodes,
            o.cells().join("</td><td>"),
            esc(&o.failure_list(": ", ", "))
        );
    }
    s.push_str("</table>");
    if let Some(a) = &report.agreement {
        let _ = write!(
            s,
            "<h2>Engine agreement</h2><p><b>{}</b></p><table><tr><th>object</th><th>robot</th>\
             <th>pairs</th><th>{} successes</th><th>{} successes</th><th>agree</th></tr>",
            esc(&a.headline()),
            esc(&a.engines[0]),
            esc(&a.engines[1])
        );
        for o in &a.objects {
            let _ = write!(
                s,
                "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                esc(&a.name(o)),
                esc(&o.robot),
                o.pairs,
                o.successes[0],
                o.successes[1],
                o.agreeing
            );
        }
        s.push_str("</table>");
        if !a.disagreements.is_empty() {
            let _ = write!(
                s,
                "<table><tr><th>disagreeing episode</th><th>{}</th><th>{}</th></tr>",
                esc(&a.engines[0]),
                esc(&a.engines[1])
            );
            for d in &a.disagreements {
                let _ = write!(
                    s,
                    "<tr><td>{}</td><td>{}</td><td>{}</td></tr>",
                    esc(&d.episode),
                    esc(&d.outcomes[0]),
                    esc(&d.outcomes[1])
                );
            }
            s.push_str("</table>");
        }
    }
    s.push_str(&super::corruption::html(&report.corruption));
    s.push_str(&super::absent::html(&report.absent_parts));
    s.push_str(&timings_table(&report.timings));
    let _ = writeln!(
        s,
        "<h2>Success per object (bars: rate; whiskers: Wilson 95 % interval)</h2>{}\
         <h2>Outcome per object</h2>{}\
         <h2>Segmentation IoU against grasp outcome (one dot per episode)</h2>{}{}\
         </body></html>",
        success_bars(report),
        failure_stacks(report),
        iou_vs_success(records),
        episode_figures(records, media)
    );
    s
}

/// The timings table ([`super::timings::Timings::cells`]) under the run's clock line.
fn timings_table(t: &super::timings::Timings) -> String {
    let (header, rows) = t.cells();
    let row = |cells: &[String], tag: &str| -> String {
        let cells: String = cells
            .iter()
            .map(|c| format!("<{tag}>{}</{tag}>", esc(c)))
            .collect();
        format!("<tr>{cells}</tr>")
    };
    let body: String = rows.iter().map(|r| row(r, "td")).collect();
    format!(
        "<h2>Timings</h2><p>{}.</p><table>{}{body}</table>",
        esc(&t.clock_line()),
        row(&header, "th")
    )
}
