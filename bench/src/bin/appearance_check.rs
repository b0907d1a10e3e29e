//! Where the appearance check's bar sits (`composite::AppearanceCheck`, `PatchTracks`' default
//! `DEFAULT_MIN_ZNCC`): the ZNCC of tracked results with their last accepted appearance, against
//! that of results on frames without the object.
//!
//! For every fixture image and tracker spec, a random walk of the thesis's hardest synthetic
//! set (`FrameStream::random_walk`, σ px per corner and frame, homography steps, noise σ 10,
//! RBF illumination, JPEG 25) is tracked by `PatchTracks` without the check; every
//! `--noise-every` frames (default 10) one frame is replaced by uniform noise. After each
//! frame the check compares each result with the reference, which is the patch on the last
//! frame whose result was within 2 px of the truth (the check's own rule would accept there).
//! Printed per spec: the results within 2 px on good frames (count, min, 0.1 % and 1 %
//! quantiles, median ZNCC) and those on noise frames (count, max, 99 % quantile, and how many
//! the trackers themselves reported as tracked), then the same for all specs; one JSON line each.
//!
//! `cargo run --release -p regtrack-bench --bin appearance_check -- [--frames N] [--sigma S]
//! [--noise-every K] [--seed S] [SPEC...]` (default 100 frames, σ 2, K 10, seed 1, the eight
//! specs of `tests/tests/adversarial.rs`).
//!
//! `--cost [--patches N]`: what the check costs instead. 64 patches (N; 40 × 40 px, 8 × 8
//! over camera.png's middle) follow a σ = 1 px random walk of the whole image in a `PatchTracks` without the
//! check; after each frame's `next_frame` two `AppearanceCheck`s check every tracked result,
//! what `PatchTracks` adds, timed on their own and alternating which goes first: one patch at a
//! time (`check`, on this thread) and all at once (`check_all`, in chunks of 16 on rayon's
//! threads, as `PatchTracks` runs it). Printed per spec: the quartiles of `next_frame` and of
//! both checks (`check_all` on the frames it ran right after `next_frame`, as in `PatchTracks`,
//! and on those it ran after the other check), and the median of the per-frame ratio of
//! `check_all` to `next_frame`. (Timing two `PatchTracks`, with
//! and without the check, side by side was tried first: two instances both with the check
//! differed by ×1.24, so that comparison measured the instances, not the check.)
use regtrack::composite::{AppearanceCheck, PatchTracks};
use regtrack::synth::{uniform_noise, Degradation, FrameStream};
use regtrack::SsmKind;
use regtrack_bench::{quantile, walk_box};
use regtrack_e2e::{fixture, KINDS_OF_TRACKER};

const IMAGES: [&str; 9] = [
    "brick.png",
    "camera.png",
    "chelsea.png",
    "clock_motion.png",
    "coffee.png",
    "coins.png",
    "gravel.png",
    "hubble_deep_field.jpg",
    "rocket.jpg",
];

#[derive(Default)]
struct Tally {
    good: Vec<f64>,
    noise: Vec<f64>,
    noise_ok: usize,
}

impl Tally {
    fn print(&mut self, spec: &str) {
        self.good.sort_by(f64::total_cmp);
        self.noise.sort_by(f64::total_cmp);
        let g = &self.good;
        let n = &self.noise;
        println!(
            "{}",
            serde_json::json!({
                "spec": spec,
                "good": {"n": g.len(), "min": quantile(g, 0.0), "q001": quantile(g, 0.001), "q01": quantile(g, 0.01), "median": quantile(g, 0.5)},
                "noise": {"n": n.len(), "reported_ok": self.noise_ok, "max": quantile(n, 1.0), "q99": quantile(n, 0.99)},
            })
        );
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let (mut frames, mut sigma, mut every, mut seed) = (100usize, 2.0f64, 10usize, 1u64);
    let mut specs: Vec<String> = Vec::new();
    let (mut cost, mut patches) = (false, 64usize);
    while let Some(a) = args.next() {
        let mut value = |what: &str| args.next().unwrap_or_else(|| panic!("{what} needs a value"));
        match a.as_str() {
            "--frames" => frames = value("--frames").parse().expect("--frames N"),
            "--sigma" => sigma = value("--sigma").parse().expect("--sigma S"),
            "--noise-every" => every = value("--noise-every").parse().expect("--noise-every K"),
            "--seed" => seed = value("--seed").parse().expect("--seed S"),
            "--cost" => cost = true,
            "--patches" => patches = value("--patches").parse().expect("--patches N"),
            s => specs.push(s.to_string()),
        }
    }
    if specs.is_empty() {
        specs = KINDS_OF_TRACKER.map(String::from).to_vec();
    }
    if cost {
        for spec in &specs {
            measure_cost(spec, frames, seed, patches);
        }
        return;
    }
    let mut all = Tally::default();
    for spec in &specs {
        let mut tally = Tally::default();
        for (m, name) in IMAGES.iter().enumerate() {
            let src = fixture(name);
            let object = walk_box(&src);
            let degradation = Degradation::thesis_illumination();
            let stream = FrameStream::new(
                &src,
                &object,
                SsmKind::Homography,
                sigma,
                frames,
                seed + m as u64,
                Some(&degradation),
            )
            .and_then(FrameStream::random_walk)
            .expect("walk");
            let mut tracks = PatchTracks::with_min_zncc(spec.parse().expect("spec"), None).expect("tracker");
            let mut check = AppearanceCheck::new(0.0).unwrap();
            let mut noise_state = 0x9e37_79b9_7f4a_7c15u64 ^ seed;
            let mut id = None;
            for (k, f) in stream.enumerate() {
                let f = f.expect("frame");
                let noisy = k > 0 && k % every == 0;
                let frame = if noisy {
                    uniform_noise(f.frame.width(), f.frame.height(), &mut noise_state)
                } else {
                    f.frame.clone()
                };
                tracks.next_frame(frame.clone()).expect("frame");
                let Some(id) = id else {
                    id = Some(tracks.add(&f.ground_truth).expect("add"));
                    check.push(&frame, &f.ground_truth);
                    continue;
                };
                let r = tracks.result(id).unwrap();
                let c = check.compare(0, &frame, &r.corners);
                let near = r.corners.alignment_error(&f.ground_truth) < 2.0;
                if noisy {
                    tally.noise.push(c.zncc);
                    tally.noise_ok += usize::from(r.status.is_ok());
                } else if near && r.status.is_ok() {
                    tally.good.push(c.zncc);
                }
                if !noisy && near {
                    check.accept(0);
                }
                if !noisy && !near {
                    // A front end re-detects the object: back on the truth, a fresh reference.
                    tracks.set_corners(id, &f.ground_truth).unwrap();
                    check.set(0, &frame, &f.ground_truth);
                }
            }
        }
        all.good.extend(&tally.good);
        all.noise.extend(&tally.noise);
        all.noise_ok += tally.noise_ok;
        tally.print(spec);
    }
    all.print("all");
}

/// The `--cost` mode (see the module docs).
fn measure_cost(spec: &str, frames: usize, seed: u64, patches: usize) {
    let src = fixture("camera.png");
    let (w, h) = (src.width() as f64, src.height() as f64);
    let object = regtrack::Quad::from_rect(0.25 * w, 0.25 * h, 0.5 * w, 0.5 * h);
    let stream = FrameStream::new(&src, &object, SsmKind::Homography, 1.0, frames, seed, None)
        .and_then(FrameStream::random_walk)
        .expect("walk");
    // A side × side lattice over the middle (8 × 8, 0.06 of the image apart, for 64).
    let side = (patches as f64).sqrt().ceil().max(2.0) as usize;
    let step = 0.42 / (side - 1) as f64;
    let boxes: Vec<regtrack::Quad> = (0..patches)
        .map(|k| {
            let (x, y) = (0.25 * w + (k % side) as f64 * step * w, 0.25 * h + (k / side) as f64 * step * h);
            regtrack::Quad::from_rect(x, y, 40.0, 40.0)
        })
        .collect();
    let mut tracks = PatchTracks::with_min_zncc(spec.parse().expect("spec"), None).expect("tracker");
    // The check one patch at a time (`check`, how PatchTracks ran it first) and all at once
    // (`check_all`, on rayon's threads: how it runs it now), on the same results, alternating
    // which goes first.
    let new_check = || AppearanceCheck::new(regtrack::composite::DEFAULT_MIN_ZNCC).unwrap();
    let (mut one, mut all) = (new_check(), new_check());
    let (mut results, mut verdicts) = (Vec::new(), vec![Ok(()); boxes.len()]);
    let (mut track_ms, mut one_ms, mut all_ms, mut all_late_ms, mut ratio) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (k, f) in stream.enumerate() {
        let frame = f.expect("frame").frame;
        let t0 = std::time::Instant::now();
        tracks.next_frame(frame.clone()).expect("frame");
        let t1 = std::time::Instant::now();
        if k == 0 {
            for b in &boxes {
                tracks.add(b).expect("add");
                one.push(&frame, b);
                all.push(&frame, b);
            }
            continue;
        }
        results.clear();
        results.extend(tracks.results().map(|(_, r)| r.status.is_ok().then_some(r.corners)));
        let mut time_one = || {
            let t = std::time::Instant::now();
            for (i, r) in results.iter().enumerate() {
                if let Some(q) = r {
                    std::hint::black_box(one.check(i, &frame, q)).ok();
                }
            }
            1e3 * t.elapsed().as_secs_f64()
        };
        let mut time_all = || {
            let t = std::time::Instant::now();
            all.check_all(&frame, &results, &mut verdicts);
            std::hint::black_box(&verdicts);
            1e3 * t.elapsed().as_secs_f64()
        };
        let (a, b) = if k % 2 == 0 {
            let a = time_one();
            (a, time_all())
        } else {
            let b = time_all();
            (time_one(), b)
        };
        let track = 1e3 * (t1 - t0).as_secs_f64();
        track_ms.push(track);
        one_ms.push(a);
        // Right after `next_frame`, as in `PatchTracks` (rayon's workers still awake), or after
        // the one-by-one check (0.2-3 ms later: they may have gone to sleep).
        if k % 2 == 0 {
            all_late_ms.push(b);
        } else {
            all_ms.push(b);
            ratio.push(b / track);
        }
    }
    for v in [&mut track_ms, &mut one_ms, &mut all_ms, &mut all_late_ms, &mut ratio] {
        v.sort_by(f64::total_cmp);
    }
    let q = |v: &[f64]| [quantile(v, 0.25), quantile(v, 0.5), quantile(v, 0.75)];
    println!(
        "{}",
        serde_json::json!({"spec": spec, "patches": patches, "frames": track_ms.len(), "next_frame_ms_q1_med_q3": q(&track_ms), "check_one_by_one_ms_q1_med_q3": q(&one_ms), "check_all_ms_q1_med_q3": q(&all_ms), "check_all_after_the_other_ms_q1_med_q3": q(&all_late_ms), "check_all_over_next_frame_median": quantile(&ratio, 0.5)})
    );
}
