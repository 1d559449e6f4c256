//! The report page: one self-contained file with the summary, every figure, the animation
//! and the scenario TOML; it loads in headless Chromium with every image decoded.

mod report_support;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use recede_cli::report;
use report_support::*;

/// The `src` of the element with `id`.
fn src_of<'a>(page: &'a str, id: &str) -> &'a str {
    let at = page
        .find(&format!("id=\"{id}\""))
        .unwrap_or_else(|| panic!("no element {id}"));
    let rest = &page[at..];
    let start = rest.find("src=\"").unwrap() + 5;
    let end = rest[start..].find('"').unwrap();
    &rest[start..start + end]
}

/// Every value of attribute `attr` in the page.
fn attributes<'a>(page: &'a str, attr: &str) -> Vec<&'a str> {
    let key = format!(" {attr}=\"");
    let mut out = vec![];
    let mut rest = page;
    while let Some(i) = rest.find(&key) {
        let after = &rest[i + key.len()..];
        let end = after.find('"').unwrap();
        out.push(&after[..end]);
        rest = &after[end..];
    }
    out
}

fn written_report(name: &str, n: usize) -> std::path::PathBuf {
    let steps = arc_run(n, [0.0, -0.3]);
    let dir = fresh_dir(name);
    report::write_report(&dir, &context(), &steps, &summary(&steps)).unwrap();
    dir
}

#[test]
fn the_page_inlines_every_figure_and_the_animation() {
    let dir = written_report("report_html_inline", 40);
    let page = std::fs::read_to_string(dir.join("index.html")).unwrap();
    for stem in report::FIGURES.iter().map(|f| f.name) {
        let src = src_of(&page, &format!("img-{stem}"));
        let b64 = src
            .strip_prefix("data:image/png;base64,")
            .unwrap_or_else(|| panic!("{stem}: not an inline PNG"));
        let png = std::fs::read(dir.join(format!("{stem}.png"))).unwrap();
        assert!(
            base64_decode(b64) == png,
            "{stem}: the inlined PNG is the file"
        );
        assert!(
            page.contains(&format!("href=\"{stem}.svg\"")),
            "{stem}: SVG linked"
        );
        assert!(page.contains(&format!("id=\"fig-{stem}\"")));
    }
    let src = src_of(&page, "img-animation");
    let b64 = src.strip_prefix("data:image/gif;base64,").unwrap();
    let gif = std::fs::read(dir.join("animation.gif")).unwrap();
    assert!(base64_decode(b64) == gif, "the inlined GIF is the file");
}

#[test]
fn the_page_is_self_contained() {
    let dir = written_report("report_html_selfcontained", 20);
    let page = std::fs::read_to_string(dir.join("index.html")).unwrap();
    assert!(page.starts_with("<!DOCTYPE html>"));
    for banned in [
        "<script", "<link", "<iframe", "@import", "url(", "http://", "https://",
    ] {
        assert!(!page.contains(banned), "the page contains {banned:?}");
    }
    let srcs = attributes(&page, "src");
    assert_eq!(srcs.len(), report::FIGURES.len() + 1);
    assert!(
        srcs.iter().all(|s| s.starts_with("data:image/")),
        "only data URIs"
    );
    let siblings: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    for href in attributes(&page, "href") {
        assert!(
            href.starts_with('#') || siblings.iter().any(|s| s == href),
            "link {href:?} goes outside the report folder"
        );
        if let Some(anchor) = href.strip_prefix('#') {
            assert!(
                page.contains(&format!("id=\"{anchor}\"")),
                "dangling #{anchor}"
            );
        }
    }
}

#[test]
fn the_page_has_the_summary_and_the_scenario_toml() {
    let steps = arc_run(33, [0.0, -0.3]);
    let mut ctx = context();
    ctx.scenario_name = "seed <&> \"quoted\"".to_string();
    let arts = report::render_report(&ctx, &steps, &summary(&steps)).unwrap();
    let page = String::from_utf8(arts.last().unwrap().bytes.clone()).unwrap();
    assert_eq!(arts.last().unwrap().file_name, "index.html");
    assert!(page.contains("seed &lt;&amp;&gt; &quot;quoted&quot;"));
    assert!(!page.contains("seed <&>"));
    assert!(
        page.contains("<tr><th>seed</th><td>42</td></tr>"),
        "context rows"
    );
    assert!(
        page.contains("<tr><th>steps</th><td>33</td></tr>"),
        "summary rows"
    );
    assert!(page.contains("<tr><th>MPC fallbacks</th><td>1</td></tr>"));
    assert!(page.contains("did not reach the goal"));
    // The TOML, verbatim but escaped.
    assert!(page.contains(
        "name = &quot;synthetic-arc&quot;\n[robot]\ndiameter = 0.3\n# &lt;not&gt; &amp; html"
    ));
}

/// Runs Chromium headless with `args` on `page`; `None` when it is not installed.
fn chromium(args: &[String], page: &Path) -> Option<(String, String)> {
    let exe = Path::new("/usr/bin/chromium");
    if !exe.exists() {
        return None;
    }
    let profile = fresh_dir(&format!(
        "report_html_chromium_profile_{}",
        page.file_stem().unwrap().to_string_lossy()
    ));
    let mut child = Command::new(exe)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
            "--virtual-time-budget=10000",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .arg(format!("file://{}", page.display()))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start chromium");
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut out, &mut s).unwrap();
        s
    });
    let err_reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut err, &mut s);
        s
    });
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            assert!(status.success(), "chromium exited with {status}");
            break;
        }
        if Instant::now() > deadline {
            child.kill().unwrap();
            let _ = child.wait();
            panic!("chromium did not finish in 120 s");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    Some((reader.join().unwrap(), err_reader.join().unwrap()))
}

#[test]
fn the_page_loads_in_headless_chromium_with_every_image_decoded() {
    let dir = written_report("report_html_chromium", 40);
    let page = std::fs::read_to_string(dir.join("index.html")).unwrap();
    // A copy of the page with a probe that records, after loading, which images decoded.
    let probe = "<script>window.addEventListener('load', () => {\
        const imgs = [...document.images];\
        const bad = imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.id);\
        document.body.setAttribute('data-check', bad.length ? 'BROKEN:' + bad.join(',') \
          : 'ALL-IMAGES-OK:' + imgs.length + ':' + imgs.map(i => i.naturalWidth).join(','));\
        });</script>";
    let probed = page.replace("</body>", &format!("{probe}</body>"));
    let check = dir.join("check.html");
    std::fs::write(&check, probed).unwrap();
    let Some((dom, log)) = chromium(&["--dump-dom".to_string()], &check) else {
        // Under CI a missing browser is a failure, not a pass; locally the skip is
        // written straight to stderr, past the test harness's capture, so it shows.
        let message = "/usr/bin/chromium is not installed (apt-get install chromium)";
        assert!(
            std::env::var("CI").map_or(true, |v| v != "true" && v != "1"),
            "CI=true and {message}: the report page is not tested"
        );
        use std::io::Write as _;
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED the_page_loads_in_headless_chromium_with_every_image_decoded: {message}"
        );
        return;
    };
    let want = format!("data-check=\"ALL-IMAGES-OK:{}:", report::FIGURES.len() + 1);
    assert!(
        dom.contains(&want),
        "not every image decoded: {}\n{log}",
        dom.find("data-check")
            .map_or("no probe result", |i| &dom[i..(i + 200).min(dom.len())])
    );
    assert!(!log.contains(":CONSOLE("), "console messages: {log}");

    // The page itself (no probe) loads and renders its content.
    let (dom, log) = chromium(&["--dump-dom".to_string()], &dir.join("index.html")).unwrap();
    assert!(dom.contains("recede run report: synthetic-arc"), "{log}");
    assert!(dom.contains("id=\"scenario-toml\""));
    assert!(!log.contains(":CONSOLE("), "console messages: {log}");

    // And a screenshot of it is not blank.
    let shot = dir.join("screenshot.png");
    chromium(
        &[
            format!("--screenshot={}", shot.display()),
            "--window-size=1200,2400".to_string(),
            "--hide-scrollbars".to_string(),
        ],
        &dir.join("index.html"),
    )
    .unwrap();
    let (w, h, rgb) = decode_png_to_rgb(&std::fs::read(&shot).unwrap());
    assert_eq!((w, h), (1200, 2400));
    let colourful = rgb
        .chunks_exact(3)
        .filter(|p| p[0].abs_diff(p[2]) > 60)
        .count();
    assert!(
        colourful > 2000,
        "the screenshot shows the figures' colours ({colourful} px)"
    );
}
