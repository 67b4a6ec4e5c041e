//! `twinplan report` on the data folder of a real `twinplan run` of the Cranfield cell (issue 12): the page holds
//! every figure, each drawing something; the picture of why the demonstrated order fails shows the pendulum's
//! finger inside a round peg (their top-view outlines overlap); and headless Chromium loads the page without an
//! error and takes its screenshot, kept as a test artefact (`target/test-artefacts/report.png`). The Chromium is the
//! one the test command's setup found or installed (`TWINPLAN_TEST_CHROMIUM`).

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use twinplan_tests::ipc::IpcWorld;
use twinplan_tests::process::Daemon;
use twinplan_tests::provisioned;

use crate::TWINPLAN;

const RUN_LIMIT: Duration = Duration::from_secs(240);
const BROWSER_LIMIT: Duration = Duration::from_secs(120);

/// One `<figure>` of the page: its opening tag and everything up to its end.
struct Figure<'a> {
    tag: &'a str,
    body: &'a str,
}

impl Figure<'_> {
    fn attr(&self, name: &str) -> Option<&str> {
        attr(self.tag, name)
    }
}

fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let at = tag.find(&key)? + key.len();
    tag[at..].split('"').next()
}

fn figures(html: &str) -> Vec<Figure<'_>> {
    let mut out = Vec::new();
    let mut rest = html;
    while let Some(start) = rest.find("<figure") {
        let from = &rest[start..];
        let tag_end = from.find('>').expect("a figure's tag ends");
        let end = from.find("</figure>").expect("every figure is closed");
        out.push(Figure { tag: &from[..=tag_end], body: &from[tag_end + 1..end] });
        rest = &from[end..];
    }
    out
}

/// Elements that draw something, in an SVG.
fn drawn(svg: &str) -> usize {
    ["<polygon", "<polyline", "<path", "<rect", "<line", "<circle", "<text"]
        .iter()
        .map(|t| svg.matches(t).count())
        .sum()
}

/// Every element closed in order (void elements and `/>` aside): the page is well formed, so no browser has to
/// guess what it meant.
fn check_well_formed(html: &str) {
    const VOID: [&str; 4] = ["meta", "br", "link", "img"];
    let mut open: Vec<&str> = Vec::new();
    let mut rest = html;
    while let Some(at) = rest.find('<') {
        rest = &rest[at + 1..];
        let end = rest.find('>').expect("every tag ends");
        let tag = &rest[..end];
        rest = &rest[end + 1..];
        if tag.starts_with('!') {
            continue;
        }
        if let Some(name) = tag.strip_prefix('/') {
            let top = open.pop().unwrap_or_else(|| panic!("</{name}> closes nothing"));
            assert_eq!(top, name.trim(), "</{name}> closes <{top}>");
            continue;
        }
        let name = tag.split(|c: char| c.is_whitespace() || c == '/').next().unwrap_or_default();
        if !tag.ends_with('/') && !VOID.contains(&name) {
            open.push(name);
        }
    }
    assert!(open.is_empty(), "left open: {open:?}");
}

/// The polygons of one view (`top` or `side`) of a failure figure, by piece, with their points in pixels.
fn polygons<'a>(figure: &Figure<'a>, view: &str) -> Vec<(&'a str, bool, Vec<[f64; 2]>)> {
    let key = format!("data-view=\"{view}\"");
    let start = figure.body.find(&key).unwrap_or_else(|| panic!("{} has a {view} view", figure.tag));
    let group = &figure.body[start..];
    let group = match group[key.len()..].find("data-view=\"") {
        Some(next) => &group[..key.len() + next],
        None => group,
    };
    group
        .split("<polygon")
        .skip(1)
        .map(|p| {
            let tag = &p[..p.find('>').expect("a polygon's tag ends")];
            let piece = attr(tag, "data-piece").expect("every polygon names its piece");
            let pair = attr(tag, "data-pair") == Some("true");
            let points = attr(tag, "points")
                .expect("points")
                .split_whitespace()
                .map(|xy| {
                    let (x, y) = xy.split_once(',').expect("x,y");
                    [x.parse().expect("x"), y.parse().expect("y")]
                })
                .collect();
            (piece, pair, points)
        })
        .collect()
}

/// Whether two convex polygons share an area: no edge normal of either separates them.
fn overlap(a: &[[f64; 2]], b: &[[f64; 2]]) -> bool {
    for poly in [a, b] {
        for i in 0..poly.len() {
            let (p, q) = (poly[i], poly[(i + 1) % poly.len()]);
            let n = [q[1] - p[1], p[0] - q[0]];
            let span = |s: &[[f64; 2]]| {
                let d: Vec<f64> = s.iter().map(|v| v[0] * n[0] + v[1] * n[1]).collect();
                (d.iter().copied().fold(f64::INFINITY, f64::min), d.iter().copied().fold(f64::NEG_INFINITY, f64::max))
            };
            let ((a0, a1), (b0, b1)) = (span(a), span(b));
            if a1.min(b1) - a0.max(b0) <= 1e-9 * n[0].hypot(n[1]) {
                return false;
            }
        }
    }
    true
}

/// The Chromium the test command's setup found or installed.
fn chromium() -> String {
    provisioned("TWINPLAN_TEST_CHROMIUM")
}

/// Runs headless Chromium on `page` with `args`; returns its stdout. As root it needs --no-sandbox; without the
/// background-networking flags it keeps trying hosts a closed network refuses.
fn browse(world: &IpcWorld, name: &str, page: &Path, args: &[&str]) -> String {
    let profile = world.path(&format!("chromium-{name}"));
    std::fs::create_dir_all(&profile).unwrap();
    let profile_arg = format!("--user-data-dir={}", profile.display());
    let url = format!("file://{}", page.display());
    let mut all = vec![
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--hide-scrollbars",
        "--enable-logging=stderr",
        "--v=0",
        &profile_arg,
    ];
    all.extend(args);
    all.push(&url);
    let (stdout, stderr) = (world.path(&format!("{name}.out")), world.path(&format!("{name}.err")));
    let binary = chromium();
    let mut browser = Daemon::start_split(name, &binary, &all, &[], &stdout, &stderr);
    let status = browser
        .wait_for_exit(BROWSER_LIMIT)
        .unwrap_or_else(|| panic!("chromium ({name}) ends within {BROWSER_LIMIT:?}:\n{}", browser.log()));
    let log = std::fs::read_to_string(&stderr).unwrap_or_default();
    assert!(status.success(), "chromium ({name}) exits 0: {status:?}\n{log}");
    // The page has no script; anything on the console is an error of the page.
    let console: Vec<&str> = log.lines().filter(|l| l.contains(":CONSOLE")).collect();
    assert!(console.is_empty(), "chromium ({name}) logged the page's console: {console:#?}");
    std::fs::read_to_string(&stdout).unwrap_or_default()
}

/// `twinplan run ARGS` in `world` to its end, successful; its data folder.
fn run_to_end(world: &IpcWorld, args: &[&str]) -> String {
    let data_arg = world.path("data").display().to_string();
    let env = world.env();
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    let all = [&["run"], args, &["--data", &data_arg, "--format", "json"]].concat();
    let mut run = Daemon::start_split("run", TWINPLAN, &all, &env, &world.path("run.json"), &world.path("run.log"));
    let status = run.wait_for_exit(RUN_LIMIT).unwrap_or_else(|| panic!("the run ends:\n{}", run.log()));
    assert!(status.success(), "the run succeeds: {status:?}\n{}", run.log());
    data_arg
}

/// `twinplan report` of the data folder into `out`, with no cell named.
fn report_of(data: &str, out: &Path) -> std::process::Output {
    Command::new(TWINPLAN)
        .args(["report", "--data", data, "--out"])
        .arg(out)
        .args(["--format", "json"])
        .env_remove("TWINPLAN_CELL")
        .output()
        .unwrap()
}

#[test]
fn the_report_of_a_cranfield_run_shows_the_finger_inside_the_round_peg_and_loads_in_chromium() {
    let browser = chromium();
    let world = IpcWorld::new("report");
    let data_arg = run_to_end(&world, &["--strategy", "model", "--episodes", "5"]);
    let out = world.path("report");
    let report = report_of(&data_arg, &out);
    assert!(report.status.success(), "{}", String::from_utf8_lossy(&report.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&report.stdout).unwrap();
    let page = out.join("report.html");
    assert_eq!(summary["report"].as_str(), Some(page.to_str().unwrap()));
    let html = std::fs::read_to_string(&page).unwrap();

    // One file that needs nothing else: no script, nothing fetched.
    check_well_formed(&html);
    assert!(!html.contains("<script") && !html.contains(" src=") && !html.contains("href=\"http"), "self-contained");
    assert!(html.contains("<svg"), "inline SVG");

    // Every figure is there and draws something.
    let figs = figures(&html);
    assert_eq!(figs.len() as u64, summary["figures"].as_u64().unwrap());
    let kinds = |k: &str| figs.iter().filter(|f| f.attr("data-figure") == Some(k)).count();
    assert_eq!(kinds("timeline"), 1);
    assert_eq!(kinds("curve"), 3);
    assert_eq!(kinds("map"), 1);
    assert!(kinds("failure") > 5, "a picture per skill and cause: {}", kinds("failure"));
    // One picture per cause, not per state: the reference run's page stays small enough to mail.
    assert!(html.len() < 500_000, "the page is {} bytes", html.len());
    assert_eq!(kinds("failure") as u64, summary["failure_figures"].as_u64().unwrap());
    for f in &figs {
        assert_eq!(f.body.matches("<svg").count().min(1), 1, "{} holds an svg", f.tag);
        assert!(drawn(f.body) >= 5, "{} draws something: {} elements", f.tag, drawn(f.body));
    }
    assert!(figs.iter().any(|f| f.attr("data-figure") == Some("map") && f.body.contains("data-path=\"plan\"")));

    // The demonstrated order fails at the pendulum, whose finger comes down inside a round peg: seen from above,
    // the two outlines overlap (the paper's Fig. 8).
    let demo = figs.iter().find(|f| f.attr("data-demonstrated") == Some("true")).expect("the demonstrated failure");
    assert_eq!(demo.attr("data-skill"), Some("pendulum"));
    assert_eq!(demo.attr("data-pair-overlaps-top"), Some("true"));
    let check_pendulum = |f: &Figure<'_>| -> bool {
        let top = polygons(f, "top");
        let pair: Vec<&(&str, bool, Vec<[f64; 2]>)> = top.iter().filter(|p| p.1).collect();
        let finger = pair.iter().find(|p| p.0.starts_with("finger_"));
        let peg = pair.iter().find(|p| p.0.starts_with("round_peg_"));
        match (finger, peg) {
            (Some(finger), Some(peg)) => {
                assert!(overlap(&finger.2, &peg.2), "{}: {} inside {}", f.tag, finger.0, peg.0);
                true
            }
            _ => false,
        }
    };
    assert!(check_pendulum(demo), "the demonstrated failure is a finger against a round peg");
    let pendulum_against_pegs =
        figs.iter().filter(|f| f.attr("data-skill") == Some("pendulum")).filter(|f| check_pendulum(f)).count();
    assert!(pendulum_against_pegs >= 2, "every pendulum-against-peg picture overlaps: {pendulum_against_pegs}");
    // Both views of the demonstrated failure say how deep and on which segment.
    assert!(demo.body.contains("mm deep") && demo.body.contains("segment 5 (descend to goal)"), "{}", demo.body.len());

    // Chromium builds the same page (nothing dropped by its parser), then takes the screenshot.
    eprintln!("opening the page in {browser}");
    let dom = browse(&world, "dump-dom", &page, &["--dump-dom"]);
    assert_eq!(figures(&dom).len(), figs.len(), "chromium's DOM holds every figure");
    let groups = dom.matches("<details").count();
    assert!(groups >= kinds("failure") - 1, "the failures are grouped: {groups} groups");
    assert!(!dom.contains("<details open"), "every group starts collapsed");
    for f in figures(&dom) {
        assert!(drawn(f.body) >= 5, "{} is not empty in chromium's DOM", f.tag);
    }
    let artefacts = Path::new(env!("CARGO_TARGET_TMPDIR")).join("report");
    std::fs::create_dir_all(&artefacts).unwrap();
    let shot = artefacts.join("report.png");
    let _ = std::fs::remove_file(&shot);
    let shot_arg = format!("--screenshot={}", shot.display());
    browse(&world, "screenshot", &page, &[&shot_arg, "--window-size=1400,3000"]);
    let png = std::fs::read(&shot).unwrap_or_else(|e| panic!("chromium wrote {}: {e}", shot.display()));
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "a PNG");
    let be = |at: usize| u32::from_be_bytes([png[at], png[at + 1], png[at + 2], png[at + 3]]);
    assert_eq!((be(16), be(20)), (1400, 3000), "the window's size");
    // A blank page of that size compresses to a few kilobytes; figures and text make far more.
    assert!(png.len() > 100_000, "the screenshot shows something: {} bytes", png.len());
    std::fs::copy(&page, artefacts.join("report.html")).unwrap();

    // The artefacts CI keeps: target/test-artefacts/.
    let target = artefacts.parent().and_then(Path::parent).expect("CARGO_TARGET_TMPDIR is target/tmp");
    let kept = target.join("test-artefacts");
    std::fs::create_dir_all(&kept).unwrap();
    std::fs::copy(&shot, kept.join("report.png")).unwrap();
    eprintln!("screenshot: {} ({} bytes)", kept.join("report.png").display(), png.len());
}

#[test]
fn a_missing_or_foreign_data_folder_is_bad_input() {
    let world = IpcWorld::new("report-bad");
    let out = world.path("out");
    let missing = world.path("no-such-folder");
    let r = Command::new(TWINPLAN).args(["report", "--data"]).arg(&missing).arg("--out").arg(&out).output().unwrap();
    assert_eq!(r.status.code(), Some(2));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains(&missing.display().to_string()) && err.contains("No such file"), "{err}");

    let empty = world.path("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let r = Command::new(TWINPLAN).args(["report", "--data"]).arg(&empty).arg("--out").arg(&out).output().unwrap();
    assert_eq!(r.status.code(), Some(2));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("journal.tpj") && err.contains("not a twinplan data folder"), "{err}");

    std::fs::write(empty.join("journal.tpj"), b"not a journal at all").unwrap();
    let r = Command::new(TWINPLAN).args(["report", "--data"]).arg(&empty).arg("--out").arg(&out).output().unwrap();
    assert_eq!(r.status.code(), Some(2), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(!out.join("report.html").exists());
}

#[test]
fn the_report_reads_the_runs_own_cell_from_its_data_folder() {
    let world = IpcWorld::new("report-cell");
    let cell_dir = world.path("pegboard");
    let generated =
        Command::new(TWINPLAN).args(["gen-cell", "pegboard", "--pegs", "3", "--out"]).arg(&cell_dir).output().unwrap();
    assert!(generated.status.success(), "{}", String::from_utf8_lossy(&generated.stderr));
    let cell = cell_dir.join("cell.toml");
    let cell_arg = cell.display().to_string();
    let data_arg = run_to_end(&world, &["--cell", &cell_arg, "--episodes", "2"]);
    std::fs::remove_dir_all(&cell_dir).unwrap();

    // The cell file is gone from where it was; the data folder kept it, and no --cell is needed.
    let r = report_of(&data_arg, &world.path("out"));
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert!(summary["cell"].as_str().is_some_and(|c| c.starts_with("pegboard")), "{summary}");
}
