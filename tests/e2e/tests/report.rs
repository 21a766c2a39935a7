//! `gait report`: one self-contained HTML file that opens in headless Chromium without console
//! errors and shows the summary, the plots and the step table (CI sets GAIT_E2E_CHROMIUM; the
//! screenshot is kept as target/e2e-report.png for a person to look at).
use std::process::Command;

use gait_e2e::*;

const WALK: &str = "recordings/lab-walk.mcap";

#[test]
fn report_of_a_recording_is_self_contained_and_renders() {
    let dir = tempfile::tempdir().unwrap();
    let html = dir.path().join("report.html");
    let out = gait(&[
        "report",
        &repo().join(WALK).to_string_lossy(),
        "-o",
        &html.to_string_lossy(),
        "--leg-length",
        "0.964",
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let page = std::fs::read_to_string(&html).unwrap();
    for section in [
        "<h2>Summary</h2>",
        "Vertical acceleration and contacts",
        "Pelvis angles over the gait cycle",
        "Step length and step time",
        "Left vs right",
        "<h2>Steps</h2>",
        "Bohannon",
        "% unsure (&lt; 0.9)",
    ] {
        assert!(page.contains(section), "missing {section}");
    }
    assert!(page.matches("<svg").count() >= 4, "plots are inline SVG");
    // On paper and on a tablet: a viewport, print styles that repeat table headers and keep
    // charts with their headings, every chart titled for screen readers, the verdict in words
    // beside its colour, one colour per side in every chart.
    assert!(page.contains(r#"<meta name="viewport""#));
    assert!(page.contains("@media print") && page.contains("thead{display:table-header-group}"));
    assert!(page.contains("h2{break-after:avoid}"));
    assert_eq!(
        page.matches("<svg").count(),
        page.matches(r#"role="img"><title>"#).count(),
        "every chart has a title"
    );
    let verdicts = ["within the range", "below the range", "above the range"]
        .iter()
        .map(|w| page.matches(w).count())
        .sum::<usize>();
    assert!(verdicts >= 7, "{verdicts} verdicts in words");
    assert!(page.matches("left blue, right red").count() >= 4);
    assert!(
        !page.contains("left red") && !page.contains("right green"),
        "no second colour scheme for the sides"
    );
    assert!(!page.contains("<script"), "no script");
    assert!(
        !page.contains("src=\"http") && !page.contains("href=\"http") && !page.contains("url(http"),
        "nothing fetched from the network"
    );
    assert!(page.len() < 2_000_000, "{} bytes", page.len());

    let Some(chromium) = std::env::var_os("GAIT_E2E_CHROMIUM") else {
        skipped("the Chromium check: set GAIT_E2E_CHROMIUM (CI does)");
        return;
    };
    let png = dir.path().join("report.png");
    let profile = dir.path().join("profile");
    let run = Command::new(&chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            "--window-size=1100,2600",
            "--enable-logging=stderr",
            "--v=0",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("--screenshot={}", png.display()))
        .arg(format!("file://{}", html.display()))
        .output()
        .expect("running chromium");
    let log = text(&run);
    assert!(run.status.success(), "{log}");
    assert!(
        !log.contains("CONSOLE") && !log.contains("Uncaught"),
        "console messages:\n{log}"
    );
    let shot = std::fs::read(&png).expect("screenshot written");
    assert!(
        shot.len() > 50_000,
        "an almost empty screenshot ({} bytes)",
        shot.len()
    );
    let keep = repo().join("target/e2e-report.png");
    let _ = std::fs::write(&keep, &shot);
    eprintln!("screenshot: {}", keep.display());
    let dom = Command::new(&chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--dump-dom",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("file://{}", html.display()))
        .output()
        .expect("running chromium");
    let dom = String::from_utf8_lossy(&dom.stdout);
    assert!(
        dom.contains("Pelvis angles over the gait cycle") && dom.contains("<svg"),
        "rendered DOM"
    );
    // Printed (Chromium prints without backgrounds by default): the verdicts are still there.
    let pdf = dir.path().join("report.pdf");
    let print = Command::new(&chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--no-pdf-header-footer",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("--print-to-pdf={}", pdf.display()))
        .arg(format!("file://{}", html.display()))
        .output()
        .expect("running chromium");
    assert!(print.status.success(), "{}", text(&print));
    let Ok(pdftotext) = Command::new("pdftotext").arg(&pdf).arg("-").output() else {
        skipped("the printed report's text: install poppler-utils (CI does)");
        return;
    };
    let printed = String::from_utf8_lossy(&pdftotext.stdout);
    assert!(
        printed.contains("the range") && printed.contains("Walking speed"),
        "the printed report says where each value stands: {printed}"
    );
}

#[test]
fn report_of_an_analysis_file() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("a.json");
    let out = gait(&[
        "analyze",
        &repo().join(WALK).to_string_lossy(),
        "--json",
        &json.to_string_lossy(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let html = dir.path().join("r.html");
    let out = gait(&[
        "report",
        &json.to_string_lossy(),
        "-o",
        &html.to_string_lossy(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let page = std::fs::read_to_string(&html).unwrap();
    assert!(page.contains("made from an analysis file") && page.contains("Pelvis angles"));
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, "{\"format\": \"other\"}").unwrap();
    assert_clean_failure(
        &gait(&[
            "report",
            &bad.to_string_lossy(),
            "-o",
            &html.to_string_lossy(),
        ]),
        "gait-analysis/1",
    );
}
