//! The 3D page (`manus view`, `simulate --view`, `transfer --view`): what it holds, checked
//! without a browser, and what it draws, checked in a headless Chromium driven over DevTools
//! (`support/browser.rs`; Debian's `chromium`, which `.ci/run` installs; the browser parts skip
//! with a message where none can be found).

mod support;

use support::manus;

use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::Arc;

use manus::output::view::Geometry;
use support::browser::{chromium, Page, SKIP};

/// `manus args` that must succeed.
fn manus_ok(args: &[&str]) {
    let run = manus(args);
    assert!(
        run.status.success(),
        "manus {args:?}: {}",
        String::from_utf8_lossy(&run.stderr)
    );
}

/// `manus simulate --motion open-close --view` into `dir/oc`.
fn open_close_with_view(dir: &Path) -> PathBuf {
    let out = dir.join("oc");
    manus_ok(&[
        "simulate",
        "--motion",
        "open-close",
        "--out",
        out.to_str().unwrap(),
        "--view",
    ]);
    out
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("manus-viewer-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The page's embedded data.
fn page_data(html: &str) -> serde_json::Value {
    let json = html
        .split("<script id=\"manus-data\" type=\"application/json\">")
        .nth(1)
        .and_then(|r| r.split("</script>").next())
        .expect("the page embeds its data");
    serde_json::from_str(json).expect("the data is JSON")
}

/// The geometry of `model` posed at the first frame of the run in `out` (the page's origin is
/// fixed by its first frame, as the page was made), and every frame's posture in the model's
/// DoF order from the run's kinematics.sto (plus settle_drift.sto where joints settled).
fn posed_at_first_frame(
    model: &Arc<manus::anatomy::Model>,
    out: &Path,
) -> (Geometry, Vec<Vec<f64>>) {
    let (kc, krows) = read_sto(&out.join("kinematics.sto"));
    let order: Vec<usize> = model
        .joint_name()
        .iter()
        .map(|n| kc.iter().position(|c| c == n).unwrap())
        .collect();
    let mut q: Vec<Vec<f64>> = krows
        .iter()
        .map(|row| order.iter().map(|&c| row[c]).collect())
        .collect();
    // The page draws the posture the hand settled at: kinematics.sto plus settle_drift.sto.
    let drift = out.join("settle_drift.sto");
    if drift.exists() {
        let (dc, drows) = read_sto(&drift);
        for (qk, row) in q.iter_mut().zip(&drows) {
            for (j, name) in model.joint_name().iter().enumerate() {
                qk[j] += row[dc.iter().position(|c| c == name).unwrap()];
            }
        }
    }
    let mut g = Geometry::new(Arc::clone(model));
    g.pose(&q[0]).unwrap();
    (g, q)
}

/// A .sto table: column names and rows (time first).
fn read_sto(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines().skip_while(|l| *l != "endheader").skip(1);
    let columns = lines
        .next()
        .unwrap()
        .split('\t')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split('\t').map(|x| x.parse().unwrap()).collect())
        .collect();
    (columns, rows)
}

#[test]
fn the_page_holds_every_frame_muscle_and_wrap_of_the_run() {
    let dir = scratch("data");
    let out = open_close_with_view(&dir);
    let html = std::fs::read_to_string(out.join("view.html")).unwrap();
    assert!(
        !html.contains("http://") && !html.contains("https://"),
        "the page loads nothing"
    );
    let data = page_data(&html);
    let hand = &data["hands"][0];
    assert_eq!(hand["frames"], 201);
    assert_eq!(hand["scene"]["muscles"].as_array().unwrap().len(), 38);
    let (model, nb, nw) = {
        let m = Arc::new(manus::anatomy::default_model());
        let g = Geometry::new(Arc::clone(&m));
        let nw = g.wrap.len() / 7;
        (m.clone(), m.n_bodies(), nw)
    };
    // Per-frame arrays of the documented sizes (base64 of gzip of little-endian f32).
    let decode = |v: &serde_json::Value| -> Vec<f32> {
        use base64::Engine as _;
        use std::io::Read as _;
        let gz = base64::engine::general_purpose::STANDARD
            .decode(v.as_str().unwrap())
            .unwrap();
        let mut b = Vec::new();
        flate2::read::GzDecoder::new(&gz[..])
            .read_to_end(&mut b)
            .unwrap();
        b.chunks(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect()
    };
    assert_eq!(decode(&hand["body"]).len(), 201 * 7 * nb);
    assert_eq!(decode(&hand["wrap"]).len(), 201 * 7 * nw);
    assert_eq!(decode(&hand["activation"]).len(), 201 * model.n_muscles());
    assert_eq!(decode(&hand["reserve"]).len(), 201 * model.n_dof());
    // The joint stops' reactions: the fingers rest on them in the open holds, pushing the PIPs
    // and DIPs into flexion only (lower-end stops); the held MCP ab/adductions may take either
    // sign.
    let stop = decode(&hand["stop"]);
    assert_eq!(stop.len(), 201 * model.n_dof());
    assert!(stop.iter().any(|x| *x > 1e-3));
    let one_sided: Vec<usize> = (0..model.n_dof())
        .filter(|&j| {
            let on_j: Vec<_> = model
                .stops()
                .iter()
                .filter(|s| s.joint.index() == j)
                .collect();
            !on_j.is_empty() && on_j.iter().all(|s| s.lower && !s.held)
        })
        .collect();
    assert_eq!(one_sided.len(), 8, "the PIPs and DIPs of fingers 2-5");
    for (k, x) in stop.iter().enumerate() {
        if one_sided.contains(&(k % model.n_dof())) {
            assert!(*x >= 0.0, "value {k}: {x}");
        }
    }
    // The same page from the result folder (manus view --results) equals it.
    let again = dir.join("again.html");
    let view = manus(&[
        "view",
        "--results",
        out.to_str().unwrap(),
        "--motion",
        "open-close",
        "--out",
        again.to_str().unwrap(),
    ]);
    assert!(
        view.status.success(),
        "{}",
        String::from_utf8_lossy(&view.stderr)
    );
    let from_files = page_data(&std::fs::read_to_string(&again).unwrap());
    // Results read back from .sto (9 significant digits) differ from the run's in the last
    // bits only: poses to 1e-6 m, angles to 1e-5 deg, forces and stop reactions to 1e-6 of the
    // largest.
    for (k, tol) in [
        ("body", 1e-6),
        ("wrap", 1e-6),
        ("angle", 1e-5),
        ("force", 1e-6),
        ("stop", 1e-6),
    ] {
        let (a, b) = (decode(&hand[k]), decode(&from_files["hands"][0][k]));
        assert_eq!(a.len(), b.len(), "{k}");
        let scale = if k == "force" || k == "stop" {
            a.iter().fold(0f32, |m, x| m.max(x.abs()))
        } else {
            1.0
        };
        let worst = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .fold(0f32, f32::max);
        assert!(worst <= tol * scale, "{k}: differs by {worst}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_transfer_page_shows_the_three_hands() {
    let dir = scratch("transfer");
    manus_ok(&[
        "transfer",
        "--preset",
        "eip-to-epl",
        "--out",
        dir.to_str().unwrap(),
        "--view",
    ]);
    let html = std::fs::read_to_string(dir.join("view.html")).unwrap();
    let data = page_data(&html);
    let labels: Vec<&str> = data["hands"]
        .as_array()
        .unwrap()
        .iter()
        .map(|h| h["scene"]["label"].as_str().unwrap())
        .collect();
    assert_eq!(labels, ["original", "lesioned", "transferred"]);
    let frames: Vec<&serde_json::Value> = data["hands"]
        .as_array()
        .unwrap()
        .iter()
        .map(|h| &h["frames"])
        .collect();
    assert!(frames.windows(2).all(|w| w[0] == w[1]), "{frames:?}");
    if let Some(browser) = chromium() {
        let mut page = Page::open(
            &browser,
            &format!("file://{}", dir.join("view.html").display()),
        );
        page.wait_for("!!(window.manusView && window.manusView.ready)");
        assert_eq!(page.eval("manusView.hands"), 3);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn results_that_do_not_match_the_model_or_motion_are_refused() {
    let dir = scratch("bad");
    let out = dir.join("oc");
    assert!(manus(&[
        "simulate",
        "--motion",
        "open-close",
        "--out",
        out.to_str().unwrap()
    ])
    .status
    .success());
    let page = dir.join("view.html");
    let view = |extra: &[&str]| {
        let mut args = vec!["view", "--results", out.to_str().unwrap()];
        args.extend_from_slice(&["--out", page.to_str().unwrap()]);
        args.extend_from_slice(extra);
        manus(&args)
    };
    let said = |o: &Output| String::from_utf8_lossy(&o.stderr).into_owned();
    // Another model: hand42 has four lumbricals the tables do not.
    let o = view(&["--model", "hand42"]);
    assert_eq!(o.status.code(), Some(2), "{}", said(&o));
    assert!(said(&o).contains("LU1"), "{}", said(&o));
    // Another movement: writing has 301 frames.
    let o = view(&["--motion", "writing"]);
    assert_eq!(o.status.code(), Some(2), "{}", said(&o));
    assert!(
        said(&o).contains("201 frames, but the motion has 301"),
        "{}",
        said(&o)
    );
    // A renamed muscle column.
    let forces = out.join("forces.sto");
    let text = std::fs::read_to_string(&forces).unwrap();
    std::fs::write(&forces, text.replacen("\tEDC\t", "\tEDX\t", 1)).unwrap();
    let o = view(&[]);
    assert_eq!(o.status.code(), Some(2), "{}", said(&o));
    assert!(
        said(&o).contains("forces.sto") && said(&o).contains("EDC") && said(&o).contains("EDX"),
        "{}",
        said(&o)
    );
    std::fs::write(&forces, text).unwrap();
    // A table one frame short.
    let strains = out.join("strains.sto");
    let text = std::fs::read_to_string(&strains).unwrap();
    let short: Vec<&str> = text.lines().collect();
    std::fs::write(&strains, short[..short.len() - 1].join("\n")).unwrap();
    let o = view(&[]);
    assert_eq!(o.status.code(), Some(2), "{}", said(&o));
    assert!(
        said(&o).contains("strains.sto") && said(&o).contains("200 frames"),
        "{}",
        said(&o)
    );
    // Not a result folder at all.
    let o = manus(&[
        "view",
        "--results",
        dir.to_str().unwrap(),
        "--out",
        page.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", said(&o));
    assert!(said(&o).contains("kinematics.sto"), "{}", said(&o));
    // Nothing was written by any of them.
    assert!(!page.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn chromium_draws_the_open_close_page() {
    let Some(browser) = chromium() else {
        eprintln!("{SKIP}");
        return;
    };
    let dir = scratch("browser");
    let out = open_close_with_view(&dir);
    // Two frames where EDC's activation differs most.
    let (columns, rows) = read_sto(&out.join("activations.sto"));
    let edc = columns.iter().position(|c| c == "EDC").unwrap();
    let by = |f: fn(f64, f64) -> bool| {
        (0..rows.len())
            .reduce(|a, b| if f(rows[b][edc], rows[a][edc]) { b } else { a })
            .unwrap()
    };
    let (low, high) = (by(|x, y| x < y), by(|x, y| x > y));
    assert!(rows[high][edc] - rows[low][edc] > 0.05);
    let page_file = out.join("view.html");
    let mut page = Page::open(&browser, &format!("file://{}", page_file.display()));
    page.wait_for("!!(window.manusView && window.manusView.ready)");
    assert_eq!(page.eval("manusView.muscles"), 38);
    assert_eq!(page.eval("manusView.frames()"), 201);
    // The two frames, and every 20th for the geometry.
    let mut frames: Vec<usize> = (0..rows.len()).step_by(20).collect();
    frames.extend([low, high]);
    let mut probed = std::collections::BTreeMap::new();
    for &k in &frames {
        let v = page.eval(&format!(
            "manusView.setFrame({k}); ({{colour: manusView.muscleColour('EDC'), drawn: manusView.drawnColours('EDC'), lengths: manusView.pathLengths({k})}})"
        ));
        probed.insert(k, v);
    }
    let (a, b) = (&probed[&low], &probed[&high]);
    assert_ne!(
        a["colour"], b["colour"],
        "EDC's colour follows its activation"
    );
    // What the renderer stroked EDC's segments with is that colour.
    for x in [a, b] {
        assert_eq!(x["drawn"].as_array().unwrap(), &[x["colour"].clone()]);
    }
    // The page's own geometry (body poses x local places, arcs and helices in 512 pieces)
    // gives every branch the model's length at those frames. 2e-7 m covers f32 positions
    // (about 2e-8 m seen) and the chords' shortfall (below 1e-9 m at 512 pieces); drawing the
    // sphere wraps as straight lines would be off by 5e-6 m.
    let model = Arc::new(manus::anatomy::default_model());
    let (mut g, q_at) = posed_at_first_frame(&model, &out);
    let mut worst = 0f64;
    for &k in &frames {
        let probed = &probed[&k];
        g.pose(&q_at[k]).unwrap();
        let want = g.branch_lengths();
        let got: Vec<f64> = probed["lengths"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert_eq!(got.len(), want.len());
        for (i, (x, y)) in got.iter().zip(&want).enumerate() {
            assert!(
                (x - y).abs() < 2e-7,
                "frame {k}, branch {i}: page {x} m, model {y} m"
            );
            worst = worst.max((x - y).abs());
        }
    }
    eprintln!("page path lengths vs the model's: largest difference {worst:.2e} m");
    // How fast it draws (software rendering, no GPU: a laptop's browser is faster).
    let ms = page.eval("manusView.benchmark(201)").as_f64().unwrap();
    let ready = page.eval("manusView.readyMs").as_f64().unwrap();
    eprintln!(
        "view.html of open-close: ready {ready:.0} ms after navigation, {ms:.2} ms to draw a frame"
    );
    // A screenshot that is not blank: many pixels away from the background, many colours.
    page.eval("manusView.setFrame(100)");
    let shot = page.screenshot();
    let decoder = png::Decoder::new(std::io::Cursor::new(shot));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let (w, h) = (info.width as usize, info.height as usize);
    // The drawing area: below the header, left of the side panel, above the footer.
    let mut drawn = 0;
    let mut colours = std::collections::HashSet::new();
    for y in 60..h - 60 {
        for x in 0..w - 340 {
            let p = &buf[(y * w + x) * channels..][..3];
            if (p[0] as i32 - 20).abs() + (p[1] as i32 - 23).abs() + (p[2] as i32 - 28).abs() > 30 {
                drawn += 1;
                colours.insert([p[0], p[1], p[2]]);
            }
        }
    }
    let area = (h - 120) * (w - 340);
    assert!(drawn * 50 > area, "{drawn} of {area} pixels drawn");
    assert!(colours.len() > 100, "{} colours", colours.len());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// An imported OpenSim model's page: the paths that wrap by OpenSim's rules (arm26's cylinders
/// and ellipsoids) and its moving path points are drawn where the kinematics has them, so the
/// page's path lengths are the polylines manus computed (to f32 coordinates) and the model's
/// lengths to the arcs' drawing (24 chords; on an ellipsoid a curve of the surface, not
/// OpenSim's own path).
#[test]
fn chromium_draws_an_opensim_model_with_its_wraps_and_moving_points() {
    let Some(browser) = chromium() else {
        eprintln!("{SKIP}");
        return;
    };
    let dir = scratch("browser-osim");
    // A 1 s movement of both coordinates (degrees), 101 frames.
    let mut csv = String::from("time,r_shoulder_elev,r_elbow_flex\n");
    for k in 0..=100 {
        let t = k as f64 / 100.0;
        let s = (std::f64::consts::PI * t).sin();
        csv.push_str(&format!(
            "{t:.2},{:.4},{:.4}\n",
            10.0 + 60.0 * s,
            5.0 + 110.0 * s
        ));
    }
    let motion = dir.join("reach.csv");
    std::fs::write(&motion, csv).unwrap();
    let osim =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/opensim/arm26_moving.osim");
    let out = dir.join("arm26");
    manus_ok(&[
        "simulate",
        "--osim",
        osim.to_str().unwrap(),
        "--motion",
        motion.to_str().unwrap(),
        "--csv-degrees",
        "--out",
        out.to_str().unwrap(),
        "--view",
    ]);
    let mut page = Page::open(
        &browser,
        &format!("file://{}", out.join("view.html").display()),
    );
    page.wait_for("!!(window.manusView && window.manusView.ready)");
    assert_eq!(page.eval("manusView.frames()"), 101);

    let import = manus::anatomy::osim::import_file(&osim).unwrap();
    let model = Arc::new(manus::anatomy::compile(&import.spec).unwrap());
    let (mut g, q_at) = posed_at_first_frame(&model, &out);
    let mut worst = 0f64;
    for k in (0..=100).step_by(10) {
        let got = page.eval(&format!(
            "manusView.setFrame({k}); manusView.pathLengths({k})"
        ));
        g.pose(&q_at[k]).unwrap();
        let want = g.branch_lengths();
        for (i, (x, y)) in got.as_array().unwrap().iter().zip(&want).enumerate() {
            let x = x.as_f64().unwrap();
            assert!(
                (x - y).abs() <= 1e-3 * y + 1e-6,
                "frame {k}, branch {i}: page {x} m, model {y} m"
            );
            worst = worst.max((x - y).abs() / y);
        }
    }
    eprintln!(
        "arm26_moving page path lengths vs the model's: largest relative difference {worst:.1e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
