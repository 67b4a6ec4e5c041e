//! `twinplan report` on the data folder of a real `twinplan run` of the Cranfield cell: the page holds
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

/// `twinplan feasibility` of a cell (None: the built-in Cranfield cell), as JSON.
fn feasibility_of(cell: Option<&str>) -> serde_json::Value {
    let mut command = Command::new(TWINPLAN);
    command.args(["feasibility", "--format", "json"]).env_remove("TWINPLAN_CELL");
    if let Some(cell) = cell {
        command.args(["--cell", cell]);
    }
    let out = command.output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

fn wait_until(what: &str, mut done: impl FnMut() -> bool) {
    let deadline = std::time::Instant::now() + RUN_LIMIT;
    while !done() {
        assert!(std::time::Instant::now() < deadline, "{what} in time");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn phase2_lines(data: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(data.join("phase2.jsonl"))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

/// The page with a script that measures, in Chromium's own layout, every two labels of one timeline or map that
/// overlap (names, times, ticks, column headers, the legend) and every column of the map with no state, and
/// writes what it found into the page as JSON (`<pre id="layout">`). The report itself has no script: this is a
/// copy for the test.
fn with_layout_check(html: &str) -> String {
    const SCRIPT: &str = r#"<script>
window.addEventListener('load', () => {
  const found = [];
  const figures = 'figure[data-figure="timeline"] svg, figure[data-figure="map"] svg';
  for (const svg of document.querySelectorAll(figures)) {
    const labels = [...svg.querySelectorAll('[data-label],[data-time],[data-tick],[data-column],[data-legend]')]
      .map(e => [e.textContent, e.getBoundingClientRect()]).filter(([, r]) => r.width > 0);
    for (let i = 0; i < labels.length; i++) {
      for (let j = i + 1; j < labels.length; j++) {
        const [a, p] = labels[i], [b, q] = labels[j];
        const w = Math.min(p.right, q.right) - Math.max(p.left, q.left);
        const h = Math.min(p.bottom, q.bottom) - Math.max(p.top, q.top);
        if (w > 0.5 && h > 0.5) found.push(a + ' overlaps ' + b);
      }
    }
    for (const c of svg.querySelectorAll('[data-column]')) {
      if (c.dataset.states === '0') found.push('column ' + c.textContent + ' is empty');
    }
  }
  const out = document.createElement('pre');
  out.id = 'layout';
  out.textContent = JSON.stringify(found);
  document.body.appendChild(out);
});
</script>"#;
    html.replace("</body>", &format!("{SCRIPT}</body>"))
}

/// Opens `html` in Chromium with the layout check: the overlapping labels and empty columns it found.
fn layout_problems(world: &IpcWorld, name: &str, html: &str) -> Vec<String> {
    let page = world.path(&format!("{name}.html"));
    std::fs::write(&page, with_layout_check(html)).unwrap();
    let dom = browse(world, name, &page, &["--dump-dom", "--window-size=1400,3000", "--virtual-time-budget=10000"]);
    let start = dom.find("<pre id=\"layout\">").unwrap_or_else(|| panic!("the layout check ran:\n{dom}"));
    let text = &dom[start + "<pre id=\"layout\">".len()..];
    let text = &text[..text.find("</pre>").expect("the check's end")];
    let text = text.replace("&quot;", "\"").replace("&amp;", "&").replace("&lt;", "<").replace("&gt;", ">");
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("the check's output {text}: {e}"))
}

/// The opening tag of the map's figure, and one attribute of it.
fn map_attr<'a>(figs: &[Figure<'a>], name: &str) -> Option<&'a str> {
    figs.iter().find(|f| f.attr("data-figure") == Some("map")).and_then(|f| attr(f.tag, name))
}

#[test]
fn the_report_of_a_cranfield_run_shows_the_finger_inside_the_round_peg_and_loads_in_chromium() {
    let browser = chromium();
    let world = IpcWorld::new("report");
    let cell = ipc_types::cell::builtin::cranfield().unwrap().cell;
    // A run with a protective stop (acknowledged) and an operator's flag raised in it.
    let data = world.path("data");
    let data_arg = data.display().to_string();
    let env = world.env();
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    let args = [
        "run",
        "--strategy",
        "model",
        "--episodes",
        "8",
        "--time-scale",
        "50",
        "--fault",
        "protective-stop@skill=3,segment=2",
        "--data",
        &data_arg,
        "--format",
        "json",
    ];
    let mut run = Daemon::start_split("run", TWINPLAN, &args, &env, &world.path("run.json"), &world.path("run.log"));
    wait_until("the protective stop", || {
        let (code, out, _) = world.operator(TWINPLAN, &["status"]);
        code == Some(0) && out.contains("\"faulted\"")
    });
    wait_until("ack accepted", || world.operator(TWINPLAN, &["ack"]).0 == Some(0));
    wait_until("two episodes", || phase2_lines(&data).len() >= 2);
    let plan: Vec<usize> = phase2_lines(&data).last().unwrap()["plan"]
        .as_array()
        .unwrap()
        .iter()
        .map(|k| k.as_u64().unwrap() as usize)
        .collect();
    let (first, second) = (cell.parts[plan[0]].name.clone(), cell.parts[plan[1]].name.clone());
    let flag =
        ["flag", "fail", "--skill", &second, "--assembled", &first, "--reason", "finger hits the jig", "--exact-state"];
    let (code, out, err) = world.operator(TWINPLAN, &flag);
    assert_eq!(code, Some(0), "{out}{err}");
    let status = run.wait_for_exit(RUN_LIMIT).unwrap_or_else(|| panic!("the run ends:\n{}", run.log()));
    assert!(status.success(), "the run succeeds: {status:?}\n{}", run.log());
    let run_doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(world.path("run.json")).unwrap()).unwrap();

    let out = world.path("report");
    let report = report_of(&data_arg, &out);
    assert!(report.status.success(), "{}", String::from_utf8_lossy(&report.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&report.stdout).unwrap();
    let page = out.join("report.html");
    assert_eq!(summary["report"].as_str(), Some(page.to_str().unwrap()));
    let html = std::fs::read_to_string(&page).unwrap();

    // The map is `feasibility`'s: 72 states; the learned plan's path reaches the complete assembly, and the
    // demonstrated order's goes six steps, to the pendulum at step 7.
    let feasibility = feasibility_of(None);
    assert_eq!(summary["states"], feasibility["reachable_states"]);
    assert_eq!(summary["states"], 72);
    assert_eq!(summary["feasible_pairs"], feasibility["feasible_pairs"]);
    assert_eq!(summary["dead_ends"], feasibility["dead_end_states"]);
    assert_eq!(summary["map_picture"], "states");
    assert_eq!(summary["plan_steps_in_map"], cell.parts.len());
    assert_eq!(summary["demonstrated_steps_in_map"], 6);
    assert_eq!(summary["demonstrated_first_failure"], 6);
    let figs = figures(&html);
    let map = figs.iter().find(|f| f.attr("data-figure") == Some("map")).expect("the map");
    assert_eq!(map.body.matches(" data-state=\"").count(), 72, "every state drawn once");
    assert_eq!(map_attr(&figs, "data-states"), Some("72"));
    assert!(html.contains(&format!("data-path=\"plan\" data-steps=\"{}\"", cell.parts.len())));
    assert!(html.contains("data-path=\"demonstrated\" data-steps=\"6\""));
    assert!(html.contains("data-fails=\"pendulum\""));
    assert!(html.contains(">9 (complete)</text>"));
    // The times are `run`'s: the planner's means.
    assert_eq!(summary["plan"], run_doc["plan"]);
    assert_eq!(summary["plan_expected_time_s"], run_doc["plan_expected_time_s"]);
    // Nine parts: the learner's dynamic program is exact, so the plan of the last episode is proven, as `plan`
    // would say, and the header says so in words.
    assert_eq!(summary["plan_proven"], serde_json::json!(true), "{summary}");
    assert_eq!(summary["plan_gap_pct"].as_f64(), Some(0.0), "{summary}");
    assert!(html.contains("proven the fastest under the planner's estimate"), "the header says it");
    // Where a step of the learned plan was never measured, both say null and the page says how many it estimates.
    let learned_row = html.find(">learned plan</text>").expect("the learned plan's row");
    let row_tag = &html[html[..learned_row].rfind("<g data-row=").unwrap()..learned_row];
    let estimated: usize = attr(row_tag, "data-estimated").unwrap().parse().unwrap();
    assert_eq!(estimated == 0, summary["plan_expected_time_s"].is_f64(), "{row_tag}");
    assert_eq!(summary["first_plan"], run_doc["first_plan"]);
    assert_eq!(summary["first_plan_expected_time_s"], run_doc["first_plan_expected_time_s"]);
    // The robot's history: the protective stop and the flag, by skill and state, in the summary and on the page.
    let failures = summary["robot_failures"].as_array().unwrap();
    assert!(failures.iter().any(|f| f["kind"] == "protective_stop"), "{summary}");
    let stops = run_doc["protective_stops"].as_array().unwrap();
    assert_eq!(failures.iter().filter(|f| f["kind"] == "protective_stop").count(), stops.len());
    for (f, stop) in failures.iter().filter(|f| f["kind"] == "protective_stop").zip(stops) {
        assert_eq!((&f["skill"], &f["assembled"]), (&stop["skill"], &stop["assembled"]));
        let row = format!("<tr data-event=\"protective stop\" data-skill=\"{}\">", f["skill"].as_str().unwrap());
        assert!(html.contains(&row), "the stop's row {row}");
    }
    let flags = summary["flag_changes"].as_array().unwrap();
    assert_eq!(flags.len(), 1, "{summary}");
    assert_eq!(flags[0]["skill"], second.as_str());
    assert_eq!(flags[0]["assembled"], serde_json::json!([first]));
    assert_eq!((&flags[0]["change"], &flags[0]["reason"]), (&"raised".into(), &"finger hits the jig".into()));
    assert!(html.contains(&format!("<tr data-event=\"flag raised\" data-skill=\"{second}\">")));
    // What the flag changed: the plan after its episode against the one before, and that plan obeys the flag.
    let episode = flags[0]["episode"].as_u64().unwrap() as usize;
    let lines = phase2_lines(&data);
    let (before, after) = (&lines[episode - 2]["plan"], &lines[episode - 1]["plan"]);
    assert_ne!(
        (&after[0], &after[1]),
        (&serde_json::json!(plan[0]), &serde_json::json!(plan[1])),
        "the flag is obeyed"
    );
    let changed = flags[0]["plan_change"].as_str().unwrap();
    assert_eq!(changed.starts_with("the plan changed from step"), before != after, "{changed}");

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
    // Each group lists its first 20 states, and says how many more its skill's rule covers.
    let mut longest = 0;
    for group in html.split("<details data-group=").skip(1) {
        let group = &group[..group.find("</details>").expect("a group ends")];
        let summary_text = &group[group.find("<summary>").expect("a summary")..];
        let in_states: usize = summary_text
            .split(" in ")
            .nth(1)
            .and_then(|t| t.split(' ').next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("a count of states: {summary_text}"));
        let listed = group.matches("<li>").count();
        assert_eq!(listed, in_states.min(20), "{summary_text}");
        let unlisted = group.split("data-states-unlisted=\"").nth(1).and_then(|t| t.split('"').next());
        assert_eq!(unlisted.map(|n| n.parse::<usize>().unwrap()), (in_states > 20).then(|| in_states - 20));
        longest = longest.max(in_states);
    }
    assert!(longest > 0, "failure groups with states");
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
    let problems = layout_problems(&world, "layout", &html);
    assert!(problems.is_empty(), "as Chromium lays the page out: {problems:#?}");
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

/// A generated cell of 48 parts: too many states to draw, so the map is the rules' precedence picture, with the
/// plan through every part; its figures are `feasibility`'s; and Chromium lays the page out with no two labels
/// over each other.
#[test]
fn the_report_of_a_48_part_cell_draws_its_rules_and_reads_well_in_chromium() {
    let world = IpcWorld::new("report-48");
    let cell_dir = world.path("cell");
    let generated = Command::new(TWINPLAN)
        .args(["gen-cell", "structured", "--parts", "48", "--seed", "3", "--out"])
        .arg(&cell_dir)
        .output()
        .unwrap();
    assert!(generated.status.success(), "{}", String::from_utf8_lossy(&generated.stderr));
    let cell_arg = cell_dir.join("cell.toml").display().to_string();
    let data_arg = run_to_end(&world, &["--cell", &cell_arg, "--episodes", "2"]);
    let out = world.path("out");
    let r = report_of(&data_arg, &out);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    let feasibility = feasibility_of(Some(&cell_arg));
    assert_eq!(summary["states"], feasibility["reachable_states"]);
    assert_eq!(summary["map_picture"], "precedence");
    let plan_len = summary["plan"].as_array().unwrap().len();
    assert_eq!(plan_len, 48);
    assert_eq!(summary["plan_steps_in_map"], 48, "the rules allow every step of the learned plan");
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    check_well_formed(&html);
    let figs = figures(&html);
    assert_eq!(map_attr(&figs, "data-picture"), Some("precedence"));
    let map = figs.iter().find(|f| f.attr("data-figure") == Some("map")).unwrap();
    assert_eq!(map.body.matches("<circle").count(), 48, "one mark per part");
    assert_eq!(map.body.matches(" data-label=\"").count(), 48, "every part named");
    assert!(map.body.contains("data-path=\"plan\" data-steps=\"48\""));
    // 48 skills are more than colours tell apart: the timeline names every bar.
    let timeline = figs.iter().find(|f| f.attr("data-figure") == Some("timeline")).unwrap();
    let rows = timeline.body.matches("<g data-row=").count();
    assert_eq!(timeline.body.matches(" data-label=\"").count(), 48 * rows, "every bar of every row named");
    let problems = layout_problems(&world, "layout-48", &html);
    assert!(problems.is_empty(), "as Chromium lays the page out: {problems:#?}");
}
