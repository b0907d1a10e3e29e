//! The C and C++ programs of `examples/` built with the system compilers against
//! `include/regtrack.h` and the library this test run built (static and shared), run on a
//! synthetic sequence of a fixture image; the C++ front end's tracks must equal those of the
//! Rust API ([`PointTracks`], [`PatchTracks`]) run the same way, to 1e-5 px.
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use regtrack_core::composite::PatchTracks;
use regtrack_core::image::load_gray;
use regtrack_core::points::PointTracks;
use regtrack_core::synth::{default_box, FrameStream};
use regtrack_core::{Plane, Quad, SsmKind};

const POINTS: usize = 200;
const KLT: &str = "klt,fb=0.5";
const MIN_DISTANCE: f64 = 7.0;
const TRACKER: &str = "esm/ncc/homography";

fn crate_dir() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Where cargo put `libregtrack_c.a` and `.so` for this test run: beside the test binary.
fn lib_dir() -> PathBuf {
    let dir = std::env::current_exe().unwrap().parent().unwrap().to_path_buf();
    for lib in ["libregtrack_c.a", "libregtrack_c.so"] {
        assert!(dir.join(lib).is_file(), "{} is missing: cargo builds it with the test", dir.join(lib).display());
    }
    dir
}

fn run(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{cmd:?} failed:\n{text}");
    text
}

/// 8-bit frames of a random walk over gravel.png (the frames the C++ program reads).
fn frames() -> Vec<Plane> {
    let src = load_gray(crate_dir().join("../../fixtures/images/gravel.png")).unwrap();
    let object = default_box(src.width(), src.height());
    let stream =
        FrameStream::new(&src, &object, SsmKind::Homography, 1.5, 16, 11, None).unwrap().random_walk().unwrap();
    stream.map(|f| f.unwrap().frame).collect()
}

fn patches(w: usize, h: usize) -> Vec<Quad> {
    let (w, h) = (w as f64, h as f64);
    vec![
        default_box(w as usize, h as usize),
        Quad::from_rect(0.15 * w, 0.2 * h, 60.0, 50.0),
        Quad::from_rect(0.6 * w, 0.55 * h, 70.0, 60.0),
    ]
}

fn write_pgm(path: &Path, p: &Plane) {
    let mut bytes = format!("P5\n# regtrack test frame\n{} {}\n255\n", p.width(), p.height()).into_bytes();
    bytes.extend(p.data().iter().map(|&v| v.round().clamp(0.0, 255.0) as u8));
    std::fs::write(path, bytes).unwrap();
}

/// The front end's loop on the Rust API, writing the C++ program's format.
fn rust_tracks(frames: &[Plane]) -> String {
    let mut out = String::new();
    let mut points = PointTracks::new(KLT.parse().unwrap()).unwrap();
    let mut batch = PatchTracks::new(TRACKER.parse().unwrap()).unwrap();
    for (f, frame) in frames.iter().enumerate() {
        points.next_frame(frame.clone()).unwrap();
        for (id, r) in points.last_update() {
            let code = regtrack_c::regtrack_point_status::from(r.status) as i32;
            writeln!(out, "{f} point {id} {:.6} {:.6} {code}", r.position.x, r.position.y).unwrap();
        }
        if points.len() < POINTS {
            let new = points.detect(POINTS - points.len(), MIN_DISTANCE).unwrap();
            for (id, p) in points.since(new.start) {
                writeln!(out, "{f} point {id} {:.6} {:.6} new", p.x, p.y).unwrap();
            }
        }
        batch.next_frame(frame.clone()).unwrap();
        if f == 0 {
            for q in patches(frame.width(), frame.height()) {
                batch.add(&q).unwrap();
            }
        }
        for (id, r) in batch.results() {
            write!(out, "{f} patch {}", id.0).unwrap();
            for c in r.corners.to_flat() {
                write!(out, " {c:.6}").unwrap();
            }
            writeln!(out, " {}", regtrack_c::regtrack_patch_status::from(r.status) as i32).unwrap();
        }
    }
    out
}

/// Line by line: the same words, numbers within 1e-5.
fn assert_same_tracks(cpp: &str, rust: &str) {
    let (a, b): (Vec<&str>, Vec<&str>) = (cpp.lines().collect(), rust.lines().collect());
    assert_eq!(a.len(), b.len(), "line counts differ");
    let mut worst = 0.0f64;
    for (i, (x, y)) in a.iter().zip(&b).enumerate() {
        let (tx, ty): (Vec<&str>, Vec<&str>) = (x.split(' ').collect(), y.split(' ').collect());
        assert_eq!(tx.len(), ty.len(), "line {}: '{x}' vs '{y}'", i + 1);
        for (u, v) in tx.iter().zip(&ty) {
            match (u.contains('.'), u.parse::<f64>(), v.parse::<f64>()) {
                (true, Ok(p), Ok(q)) => worst = worst.max((p - q).abs()),
                _ => assert_eq!(u, v, "line {}: '{x}' vs '{y}'", i + 1),
            }
        }
    }
    eprintln!("compared {} track lines: largest coordinate difference {worst} px", a.len());
    assert!(worst <= 1e-5, "largest coordinate difference {worst} px");
}

#[test]
fn cpp_front_end_tracks_equal_the_rust_api() {
    let want = front_end_equals_the_rust_api(frames(), "plain");
    assert!(want.lines().filter(|l| l.ends_with(" new")).count() > POINTS, "the sequence loses and replenishes tracks");
}

/// Frames without the object in the middle of the sequence: through the C ABI, every patch
/// fails there (status codes from `REGTRACK_PATCH_LEFT_IMAGE` on), as through the Rust API.
#[test]
fn cpp_front_end_fails_patches_on_frames_without_the_object() {
    let mut frames = frames();
    let (w, h) = (frames[0].width(), frames[0].height());
    frames[5] = Plane::from_fn(w, h, |_, _| 0.0);
    frames[9] = regtrack_core::synth::uniform_noise(w, h, &mut 0x2545_f491_4f6c_dd1du64);
    let want = front_end_equals_the_rust_api(frames, "adversarial");
    for f in [5, 9] {
        let codes: Vec<i32> = want
            .lines()
            .filter(|l| l.starts_with(&format!("{f} patch ")))
            .map(|l| l.rsplit(' ').next().unwrap().parse().unwrap())
            .collect();
        let failed = regtrack_c::regtrack_patch_status::REGTRACK_PATCH_LEFT_IMAGE as i32;
        assert!(codes.len() == 3 && codes.iter().all(|&c| c >= failed), "frame {f}: {codes:?}");
    }
    let last: Vec<i32> = want
        .lines()
        .filter(|l| l.starts_with("15 patch "))
        .map(|l| l.rsplit(' ').next().unwrap().parse().unwrap())
        .collect();
    assert!(last.iter().all(|&c| c == 1 || c == 2), "tracked again at the end: {last:?}");
}

/// Runs the C++ front end (static and shared builds) on `frames` and checks that its tracks
/// equal the Rust API's; returns those.
fn front_end_equals_the_rust_api(frames: Vec<Plane>, name: &str) -> String {
    let libs = lib_dir();
    let dir = std::env::temp_dir().join(format!("regtrack-frontend-{name}-{}", std::process::id()));
    let frames_dir = dir.join("frames");
    std::fs::create_dir_all(&frames_dir).unwrap();
    for (i, f) in frames.iter().enumerate() {
        write_pgm(&frames_dir.join(format!("frame{i:05}.pgm")), f);
    }
    // What the C++ program sees: the frames as 8-bit pixels.
    let frames: Vec<Plane> = frames
        .iter()
        .map(|p| {
            Plane::new(p.width(), p.height(), p.data().iter().map(|v| v.round().clamp(0.0, 255.0)).collect()).unwrap()
        })
        .collect();
    let mut pf = String::new();
    for q in patches(frames[0].width(), frames[0].height()) {
        let c = q.to_flat().map(|v| v.to_string());
        writeln!(pf, "{}", c.join(" ")).unwrap();
    }
    std::fs::write(dir.join("patches.txt"), pf).unwrap();

    let include = crate_dir().join("include");
    let source = crate_dir().join("examples/frontend.cpp");
    let (stat, shared) = (dir.join("frontend-static"), dir.join("frontend-shared"));
    let gxx = |out: &Path| {
        let mut c = Command::new("g++");
        c.args(["-std=c++17", "-O2", "-Wall", "-Wextra", "-Werror", "-I"])
            .arg(&include)
            .arg(&source)
            .arg("-o")
            .arg(out);
        c
    };
    run(gxx(&stat).arg(libs.join("libregtrack_c.a")).args(["-lpthread", "-ldl", "-lm"]));
    run(gxx(&shared).arg("-L").arg(&libs).arg("-lregtrack_c").arg(format!("-Wl,-rpath,{}", libs.display())));
    let want = rust_tracks(&frames);
    for exe in [&stat, &shared] {
        let out = dir.join("tracks.txt");
        let mut cmd = Command::new(exe);
        cmd.arg(&frames_dir).arg(&out).args(["--points", &POINTS.to_string(), "--klt", KLT]);
        cmd.args(["--min-distance", &MIN_DISTANCE.to_string(), "--tracker", TRACKER])
            .arg("--patches")
            .arg(dir.join("patches.txt"));
        let said = run(&mut cmd);
        assert!(said.contains(&format!("{} frames", frames.len())), "{said}");
        assert_same_tracks(&std::fs::read_to_string(&out).unwrap(), &want);
    }
    // The shared library is the one the second program loaded.
    let ldd = run(Command::new("ldd").arg(&shared));
    assert!(ldd.contains("libregtrack_c.so"), "{ldd}");
    std::fs::remove_dir_all(&dir).ok();
    want
}

#[test]
fn c_program_sees_misuse_as_status_codes() {
    let libs = lib_dir();
    let dir = std::env::temp_dir().join(format!("regtrack-c-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let exe = dir.join("misuse");
    let mut cc = Command::new("gcc");
    cc.args(["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-I"]).arg(crate_dir().join("include"));
    cc.arg(crate_dir().join("examples/misuse.c")).arg("-o").arg(&exe).arg(libs.join("libregtrack_c.a"));
    run(cc.args(["-lpthread", "-ldl", "-lm"]));
    let out = run(&mut Command::new(&exe));
    assert!(out.contains("0 failures") && !out.contains("FAIL "), "{out}");
    assert!(out.contains("double free: REGTRACK_INVALID_HANDLE"), "{out}");
    std::fs::remove_dir_all(&dir).ok();
}
