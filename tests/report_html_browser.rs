//! `report.html` opened as a person would: headless Chromium from Debian's
//! `chromium` and `chromium-driver` packages, driven over WebDriver. The page
//! must load without console errors, draw one polyline per link for the
//! simulated and the planned boom, put the drawn tip on `sim.csv`'s final
//! tip when the slider is moved to its end, advance time on play, and show
//! the boom's colour in a screenshot. Skips (with a message) only when the
//! browser or its driver is not installed.
//!
//! `BOOMPLAN_SCREENSHOT=FILE` also saves the screenshot (the README's
//! `docs/report-html.png` is made this way).

use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use fantoccini::wd::WebDriverCompatibleCommand;
use fantoccini::{ClientBuilder, Locator};
use serde_json::{Value, json};

const CHROMIUM: &str = "/usr/bin/chromium";
const DRIVER: &str = "/usr/bin/chromedriver";
/// The simulated boom's stroke colour in page.js (`SIM`).
const BOOM_RGB: [u8; 3] = [0x1f, 0x5f, 0xbf];

/// chromedriver, stopped when dropped.
struct Driver(Child);
impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// chromedriver's log endpoint (`goog:loggingPrefs`): the browser console.
#[derive(Debug)]
struct BrowserLog;
impl WebDriverCompatibleCommand for BrowserLog {
    fn endpoint(
        &self,
        base: &url::Url,
        session: Option<&str>,
    ) -> Result<url::Url, url::ParseError> {
        base.join(&format!("session/{}/se/log", session.unwrap_or("")))
    }
    fn method_and_body(&self, _: &url::Url) -> (http::Method, Option<String>) {
        (
            http::Method::POST,
            Some(json!({"type": "browser"}).to_string()),
        )
    }
}

fn csv_last(p: &Path, names: &[&str]) -> Vec<f64> {
    let text = std::fs::read_to_string(p).unwrap();
    let mut lines = text.lines();
    let h: Vec<&str> = lines.next().unwrap().split(',').collect();
    let last: Vec<f64> = lines
        .last()
        .unwrap()
        .split(',')
        .map(|c| c.parse().unwrap_or(f64::NAN))
        .collect();
    names
        .iter()
        .map(|n| last[h.iter().position(|c| c == n).unwrap()])
        .collect()
}

fn solve_crane(dir: &Path) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("problems/knuckle-crane-3");
    let out = dir.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_boomplan"))
        .arg("solve")
        .arg(p.join("path.csv"))
        .arg("--boom")
        .arg(p.join("boom.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

fn points(attr: &str) -> Vec<[f64; 2]> {
    attr.split_whitespace()
        .map(|p| {
            let mut it = p.split(',').map(|v| v.parse::<f64>().unwrap());
            [it.next().unwrap(), it.next().unwrap()]
        })
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn report_page_in_headless_chromium() {
    if !Path::new(CHROMIUM).is_file() || !Path::new(DRIVER).is_file() {
        eprintln!(
            "SKIPPED report_page_in_headless_chromium: {CHROMIUM} or {DRIVER} is not installed \
             (apt-get install chromium chromium-driver)"
        );
        return;
    }
    let d = tempfile::TempDir::new().unwrap();
    let out = solve_crane(d.path());
    let page = out.join("report.html");

    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let _driver = Driver(
        Command::new(DRIVER)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start chromedriver"),
    );
    let t0 = Instant::now();
    while TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "chromedriver did not listen"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let caps = json!({
        "goog:chromeOptions": {
            "binary": CHROMIUM,
            "args": ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                     "--window-size=1100,1000", "--hide-scrollbars"]
        },
        "goog:loggingPrefs": {"browser": "ALL"}
    });
    let caps = match caps {
        Value::Object(m) => m,
        _ => unreachable!(),
    };
    let c = ClientBuilder::new(hyper_util::client::legacy::connect::HttpConnector::new())
        .capabilities(caps)
        .connect(&format!("http://127.0.0.1:{port}"))
        .await
        .expect("WebDriver session");
    let url = format!("file://{}", page.canonicalize().unwrap().display());
    c.goto(&url).await.unwrap();

    // no console errors
    let log = c.issue_cmd(BrowserLog).await.unwrap();
    let severe: Vec<&Value> = log
        .as_array()
        .map(|a| a.iter().filter(|e| e["level"] == "SEVERE").collect())
        .unwrap_or_default();
    assert!(severe.is_empty(), "console errors: {severe:?}");

    // one polyline per link, simulated and planned
    let sim_links = c
        .find_all(Locator::Css("#boom polyline.link.sim"))
        .await
        .unwrap();
    let plan_links = c
        .find_all(Locator::Css("#boom polyline.link.plan"))
        .await
        .unwrap();
    assert_eq!((sim_links.len(), plan_links.len()), (3, 3));
    assert_eq!(
        c.find_all(Locator::Css("#boom line.cyl"))
            .await
            .unwrap()
            .len(),
        3
    );
    assert!(c.find_all(Locator::Css(".plot")).await.unwrap().len() >= 6);

    // the slider to its end (End key): the drawn tip is sim.csv's final tip
    let tip_of = |pts: Vec<[f64; 2]>| *pts.last().unwrap();
    let start = tip_of(points(&sim_links[2].attr("points").await.unwrap().unwrap()));
    let slider = c.find(Locator::Id("slider")).await.unwrap();
    slider.send_keys("\u{E010}").await.unwrap();
    let end = tip_of(points(&sim_links[2].attr("points").await.unwrap().unwrap()));
    let svg = c.find(Locator::Id("boom")).await.unwrap();
    let mut tf = [0.0; 5];
    for (v, k) in tf
        .iter_mut()
        .zip(["data-scale", "data-x0", "data-y0", "data-ox", "data-oy"])
    {
        *v = svg.attr(k).await.unwrap().unwrap().parse().unwrap();
    }
    let last = csv_last(&out.join("sim.csv"), &["tip_x", "tip_y"]);
    let want = [
        tf[3] + (last[0] - tf[1]) * tf[0],
        tf[4] - (last[1] - tf[2]) * tf[0],
    ];
    let miss = (end[0] - want[0]).hypot(end[1] - want[1]);
    assert!(
        miss < 0.5,
        "drawn tip {end:?} px, simulated final tip at {want:?} px"
    );
    assert!(
        (end[0] - start[0]).hypot(end[1] - start[1]) > 20.0,
        "the tip moved on the page"
    );

    // play advances time
    slider.send_keys("\u{E011}").await.unwrap(); // Home
    let t_at = |v: Value| v.as_f64().unwrap();
    let t_before = t_at(
        c.execute("return window.boomplan.state.t", vec![])
            .await
            .unwrap(),
    );
    c.find(Locator::Id("play"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    tokio::time::sleep(Duration::from_millis(800)).await;
    let t_after = t_at(
        c.execute("return window.boomplan.state.t", vec![])
            .await
            .unwrap(),
    );
    assert!(t_after > t_before + 0.1, "play: t {t_before} -> {t_after}");
    c.find(Locator::Id("play"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();

    // a screenshot with the boom in it
    slider.send_keys("\u{E010}").await.unwrap();
    let shot = c.screenshot().await.unwrap();
    let dec = png::Decoder::new(std::io::Cursor::new(&shot));
    let mut rd = dec.read_info().unwrap();
    let mut buf = vec![0; rd.output_buffer_size().unwrap()];
    let info = rd.next_frame(&mut buf).unwrap();
    let ch = info.color_type.samples();
    // inside the boom drawing only (the slider's own blue is elsewhere)
    let r = c
        .execute(
            "var r = document.getElementById('boom').getBoundingClientRect(); \
             return [r.left, r.top, r.right, r.bottom];",
            vec![],
        )
        .await
        .unwrap();
    let r: Vec<usize> = r
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap() as usize)
        .collect();
    let w = info.width as usize;
    let boom_px = buf[..info.buffer_size()]
        .chunks(ch)
        .enumerate()
        .filter(|(k, _)| (r[0]..r[2]).contains(&(k % w)) && (r[1]..r[3]).contains(&(k / w)))
        .filter(|(_, p)| (0..3).all(|i| (p[i] as i32 - BOOM_RGB[i] as i32).abs() <= 12))
        .count();
    assert!(boom_px > 1500, "{boom_px} pixels of the boom's colour");
    if let Ok(f) = std::env::var("BOOMPLAN_SCREENSHOT") {
        std::fs::write(&f, &shot).unwrap();
    }
    c.close().await.unwrap();
}
