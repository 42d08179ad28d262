//! Headless Chromium for the viewer's tests: found on PATH (Debian's `chromium`; `.ci/run`
//! installs it) or at MANUS_CHROMIUM, started with a fresh profile and no network services,
//! and driven over the DevTools protocol (one page, `Runtime.evaluate`). Real time runs (no
//! virtual-time budget), so what a page measures with `performance.now()` is real.

// Each test file uses part of this module.
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The browser to use, or None (the caller skips with a message).
pub fn chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("MANUS_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    let path = std::env::var_os("PATH")?;
    ["chromium", "chromium-browser", "google-chrome"]
        .iter()
        .flat_map(|name| std::env::split_paths(&path).map(move |d| d.join(name)))
        .find(|p| p.is_file())
}

pub const SKIP: &str =
    "skipped: no Chromium found (install Debian's `chromium`, or set MANUS_CHROMIUM)";

/// The flags every run uses (headless, as root, on a machine without network services).
pub const FLAGS: [&str; 9] = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
];

/// A browser showing one page, killed when dropped.
pub struct Page {
    child: Child,
    profile: PathBuf,
    ws: tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<TcpStream>>,
    id: u64,
}

impl Drop for Page {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(&self.profile);
    }
}

/// An HTTP/1.1 GET (DevTools does not answer 1.0) read to its Content-Length.
fn get(addr: &str, path: &str) -> String {
    let mut s = BufReader::new(TcpStream::connect(addr).unwrap());
    s.get_ref()
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    write!(s.get_mut(), "GET {path} HTTP/1.1\r\nHost: {addr}\r\n\r\n").unwrap();
    let mut length = 0;
    loop {
        let mut h = String::new();
        s.read_line(&mut h).unwrap();
        if h == "\r\n" || h.is_empty() {
            break;
        }
        if let Some((k, v)) = h.split_once(':') {
            if k.eq_ignore_ascii_case("content-length") {
                length = v.trim().parse().unwrap();
            }
        }
    }
    let mut body = vec![0; length];
    s.read_exact(&mut body).unwrap();
    String::from_utf8_lossy(&body).into_owned()
}

impl Page {
    /// Opens `url` in `browser` at 1200 x 800. A browser that exits before it listens (seen
    /// once in CI when two started at the same moment) is started again, up to three times;
    /// the tests of one binary start their browsers one at a time.
    pub fn open(browser: &Path, url: &str) -> Page {
        static STARTING: std::sync::Mutex<()> = std::sync::Mutex::new(());
        static COUNT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let _one_at_a_time = STARTING.lock().unwrap_or_else(|e| e.into_inner());
        let mut said = String::new();
        for _attempt in 0..3 {
            let profile = std::env::temp_dir().join(format!(
                "manus-chromium-{}-{}",
                std::process::id(),
                COUNT.fetch_add(1, std::sync::atomic::Ordering::SeqCst)
            ));
            let mut child = Command::new(browser)
                .args(FLAGS)
                .args(["--remote-debugging-port=0", "--window-size=1200,800"])
                .arg(format!("--user-data-dir={}", profile.display()))
                .arg(url)
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .expect("chromium starts");
            let mut err = BufReader::new(child.stderr.take().unwrap());
            // "DevTools listening on ws://127.0.0.1:PORT/devtools/browser/..."
            let mut devtools = None;
            loop {
                let mut line = String::new();
                if err.read_line(&mut line).unwrap_or(0) == 0 {
                    break;
                }
                if let Some(rest) = line.split("ws://").nth(1) {
                    devtools = Some(rest.split('/').next().unwrap().to_string());
                    break;
                }
                said.push_str(&line);
            }
            let Some(devtools) = devtools else {
                let _ = child.kill();
                let _ = child.wait();
                let _ = std::fs::remove_dir_all(&profile);
                continue;
            };
            return Page::attach(child, profile, err, &devtools);
        }
        panic!("chromium ended three times without DevTools; it said:\n{said}");
    }

    fn attach(
        child: Child,
        profile: PathBuf,
        err: BufReader<std::process::ChildStderr>,
        devtools: &str,
    ) -> Page {
        std::thread::spawn(move || for _ in err.lines() {});
        let start = Instant::now();
        let ws_url = loop {
            let list: serde_json::Value =
                serde_json::from_str(&get(devtools, "/json/list")).unwrap_or_default();
            let page = list.as_array().and_then(|l| {
                l.iter().find(|t| {
                    t["type"] == "page" && t["url"].as_str().is_some_and(|u| u != "about:blank")
                })
            });
            if let Some(url) = page.and_then(|p| p["webSocketDebuggerUrl"].as_str()) {
                break url.to_string();
            }
            assert!(
                start.elapsed() < Duration::from_secs(60),
                "no page in DevTools"
            );
            std::thread::sleep(Duration::from_millis(100));
        };
        let (ws, _) = tungstenite::connect(ws_url.as_str()).unwrap();
        Page {
            child,
            profile,
            ws,
            id: 0,
        }
    }

    /// A DevTools command's result.
    pub fn call(&mut self, method: &str, params: serde_json::Value) -> serde_json::Value {
        self.id += 1;
        let msg = serde_json::json!({"id": self.id, "method": method, "params": params});
        self.ws
            .send(tungstenite::Message::text(msg.to_string()))
            .unwrap();
        loop {
            let m = self.ws.read().unwrap();
            if let Ok(text) = m.to_text() {
                let v: serde_json::Value = serde_json::from_str(text).unwrap_or_default();
                if v["id"] == self.id {
                    return v["result"].clone();
                }
            }
        }
    }

    /// The value of JavaScript expression `expr` in the page (promises awaited).
    pub fn eval(&mut self, expr: &str) -> serde_json::Value {
        let r = self.call(
            "Runtime.evaluate",
            serde_json::json!({"expression": expr, "returnByValue": true, "awaitPromise": true}),
        );
        r["result"]["value"].clone()
    }

    /// Waits (up to a minute) until `expr` is true.
    pub fn wait_for(&mut self, expr: &str) {
        let start = Instant::now();
        while self.eval(expr) != serde_json::Value::Bool(true) {
            assert!(
                start.elapsed() < Duration::from_secs(60),
                "timed out waiting for {expr}"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// A PNG of the page as shown.
    pub fn screenshot(&mut self) -> Vec<u8> {
        use base64::Engine as _;
        let r = self.call(
            "Page.captureScreenshot",
            serde_json::json!({"format": "png"}),
        );
        base64::engine::general_purpose::STANDARD
            .decode(r["data"].as_str().expect("a screenshot"))
            .unwrap()
    }
}
