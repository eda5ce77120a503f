//! The console page in a real browser: headless Chromium loads `/` from the
//! real daemon while crane-sim drives a move, then (1) the DOM it rendered
//! must show both axes and a drawn live chart, (2) its screenshot must hold
//! chart ink (the series colours appear nowhere else on the page).
//!
//! Needs Debian's `chromium` (.ci/run installs it). Without it the test fails
//! when `CI` is set and is skipped (with a note) otherwise.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crane_testkit::console::{commissioned_config, Daemon};
use crane_testkit::sim::run_connected;

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();

fn chromium() -> Option<PathBuf> {
    let names = ["chromium", "chromium-browser", "google-chrome"];
    let from_env = std::env::var_os("CHROMIUM").map(PathBuf::from);
    from_env
        .into_iter()
        .chain(names.iter().map(PathBuf::from))
        .find(|exe| {
            Command::new(exe)
                .arg("--version")
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status()
                .is_ok_and(|s| s.success())
        })
}

/// Run headless Chromium on `url` with `mode` (`--dump-dom` or
/// `--screenshot=FILE`); its stdout.
fn headless(exe: &Path, profile: &Path, mode: &str, url: &str) -> String {
    let out = Command::new(exe)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-dev-shm-usage",
            "--no-first-run",
            "--hide-scrollbars",
            "--window-size=1400,1100",
            "--virtual-time-budget=6000",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(mode)
        .arg(url)
        .stdin(Stdio::null())
        .output()
        .expect("run chromium");
    assert!(
        out.status.success(),
        "chromium {mode} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Pixels within `tol` of `rgb`.
fn count_colour(img: &image::RgbaImage, rgb: [u8; 3], tol: i32) -> usize {
    img.pixels()
        .filter(|p| {
            (0..3).all(|i| (i32::from(p.0[i]) - i32::from(rgb[i])).abs() <= tol) && p.0[3] > 200
        })
        .count()
}

#[test]
fn headless_chromium_renders_both_axes_and_a_chart() {
    let Some(exe) = chromium() else {
        crane_testkit::tool::missing("chromium (apt-get install chromium)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let config = commissioned_config(BIN, dir.path(), "paper_8m");
    let d = Daemon::start(BIN, Some(&config));
    let url = format!("http://{}/", d.http);

    // A move in the background, so the live chart has motion to draw.
    let sim = {
        let (modbus, config) = (d.modbus, config.clone());
        std::thread::spawn(move || run_connected(BIN, modbus, &config, "paper_8m"))
    };
    let t0 = Instant::now();
    loop {
        let (_, body) = d.get("/api/status");
        let v: serde_json::Value = serde_json::from_str(&body).unwrap();
        if v["axes"][1]["stage"]
            .as_u64()
            .is_some_and(|s| (1..=5).contains(&s))
        {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "no move started: {body}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }

    let dom = headless(&exe, &dir.path().join("p1"), "--dump-dom", &url);
    for axis in ["bridge", "trolley"] {
        assert!(
            dom.contains(&format!("id=\"axis-{axis}\"")),
            "axis {axis} not rendered:\n{dom}"
        );
    }
    assert!(
        dom.contains("data-live-chart=\"drawn\""),
        "live chart not drawn:\n{dom}"
    );
    assert!(dom.contains("class=\"uplot"), "no uPlot chart in the DOM");
    // The braking distances the next move would use, per axis.
    assert!(
        dom.contains("braking distance (mm), configured table") && dom.contains("v_b (m/s)"),
        "no braking table:\n{dom}"
    );

    let png = dir.path().join("console.png");
    headless(
        &exe,
        &dir.path().join("p2"),
        &format!("--screenshot={}", png.display()),
        &url,
    );
    let img = image::open(&png).expect("screenshot is a PNG").to_rgba8();
    let (w, h) = img.dimensions();
    assert!(w >= 1000 && h >= 800, "screenshot {w}×{h}");
    // The trolley's series colour (#e65100) is used only by chart lines.
    let ink = count_colour(&img, [0xe6, 0x51, 0x00], 40);
    assert!(ink >= 100, "no chart ink in the screenshot ({ink} px)");
    let target = Path::new(env!("CARGO_TARGET_TMPDIR")).join("console.png");
    let _ = std::fs::copy(&png, &target);
    eprintln!(
        "screenshot {w}×{h}, {ink} px of chart ink: {}",
        target.display()
    );

    // 1 = accuracy expectations missed (a loaded machine): not this test's subject.
    let (code, _, text) = sim.join().unwrap();
    assert!(code == 0 || code == 1, "{text}");
}
