//! The C ABI's misuse cases, called as a C program would: NULL pointers, wrong sizes and
//! strides, formats that do not exist, freed and made-up handles, bad configuration strings,
//! short buffers, calls in the wrong order. Each returns its status code and a message, and
//! leaves the handle usable; none crashes.
use std::ffi::{c_char, CStr, CString};
use std::ptr::{null, null_mut};

use regtrack_c::*;

/// The calling thread's last error message.
fn last_error() -> String {
    let n = unsafe { regtrack_last_error(null_mut(), 0) };
    let mut buf = vec![0 as c_char; n + 1];
    assert_eq!(unsafe { regtrack_last_error(buf.as_mut_ptr(), buf.len()) }, n);
    unsafe { CStr::from_ptr(buf.as_ptr()) }.to_str().unwrap().to_string()
}

/// Asserts that `status` is `want` and the message contains `words`.
#[track_caller]
fn fails(status: regtrack_status, want: regtrack_status, words: &str) {
    assert_eq!(status, want, "message: {}", last_error());
    let m = last_error();
    assert!(m.contains(words), "'{m}' lacks '{words}'");
}

/// A textured 8-bit frame, `dx` px to the right.
fn frame(w: usize, h: usize, dx: f64) -> Vec<u8> {
    (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f64 - dx, (i / w) as f64);
            (128.0 + 50.0 * ((x * 0.21).sin() * (y * 0.17).cos() + (0.13 * (x + y)).sin())) as u8
        })
        .collect()
}

fn image(data: &[u8], w: u32, h: u32) -> regtrack_image {
    regtrack_image { data: data.as_ptr().cast(), width: w, height: h, stride: w as usize, format: REGTRACK_U8 }
}

fn points(config: &str) -> regtrack_points {
    let c = CString::new(config).unwrap();
    let mut p = regtrack_points::default();
    assert_eq!(unsafe { regtrack_points_new(c.as_ptr(), &mut p) }, REGTRACK_OK, "{}", last_error());
    p
}

#[test]
fn configuration_strings() {
    let mut p = regtrack_points::default();
    fails(unsafe { regtrack_points_new(null(), &mut p) }, REGTRACK_NULL_POINTER, "config is NULL");
    fails(unsafe { regtrack_points_new(c"klt".as_ptr(), null_mut()) }, REGTRACK_NULL_POINTER, "out is NULL");
    fails(unsafe { regtrack_points_new(c"klt,window=4".as_ptr(), &mut p) }, REGTRACK_INVALID_CONFIG, "must be odd");
    fails(unsafe { regtrack_points_new(c"esm/ssd".as_ptr(), &mut p) }, REGTRACK_INVALID_CONFIG, "klt[,option");
    let not_utf8 = [0xffu8 as c_char, 0];
    fails(unsafe { regtrack_points_new(not_utf8.as_ptr(), &mut p) }, REGTRACK_INVALID_ARGUMENT, "not UTF-8");
    assert_eq!(p, regtrack_points::default(), "no handle on failure");
    let mut b = regtrack_batch::default();
    fails(unsafe { regtrack_batch_new(c"esm/nonsense".as_ptr(), &mut b) }, REGTRACK_INVALID_CONFIG, "nonsense");
    fails(unsafe { regtrack_batch_new(c"".as_ptr(), &mut b) }, REGTRACK_INVALID_CONFIG, "tracker ''");
    fails(unsafe { regtrack_batch_new(null(), &mut b) }, REGTRACK_NULL_POINTER, "config is NULL");
    assert_eq!(b, regtrack_batch::default());
    for ok in ["esm/ncc/homography", "lmes", "pffc", "grid,grid=5x5,patch=15 + iclk/ssd"] {
        let c = CString::new(ok).unwrap();
        assert_eq!(unsafe { regtrack_batch_new(c.as_ptr(), &mut b) }, REGTRACK_OK, "{ok}: {}", last_error());
        // The appearance check's bar must be in [-1, 1]; off, any value goes.
        for bad in [1.5, -3.0, f64::NAN, f64::INFINITY] {
            fails(regtrack_batch_set_appearance_check(b, 1, bad), REGTRACK_INVALID_CONFIG, "min_zncc");
        }
        assert_eq!(regtrack_batch_set_appearance_check(b, 1, 0.5), REGTRACK_OK);
        assert_eq!(regtrack_batch_set_appearance_check(b, 0, f64::NAN), REGTRACK_OK);
        assert_eq!(regtrack_batch_free(b), REGTRACK_OK);
        fails(regtrack_batch_set_appearance_check(b, 1, 0.5), REGTRACK_INVALID_HANDLE, "");
    }
}

#[test]
fn freed_zeroed_and_foreign_handles() {
    let p = points("klt");
    assert_eq!(regtrack_points_free(p), REGTRACK_OK);
    fails(regtrack_points_free(p), REGTRACK_INVALID_HANDLE, "not a live point tracker handle");
    let img = frame(64, 48, 0.0);
    fails(unsafe { regtrack_points_next_frame(p, &image(&img, 64, 48)) }, REGTRACK_INVALID_HANDLE, "freed");
    let mut n = 7;
    fails(unsafe { regtrack_points_count(p, &mut n) }, REGTRACK_INVALID_HANDLE, "point tracker");
    assert_eq!(n, 7, "nothing written on failure");
    fails(regtrack_points_remove(regtrack_points::default(), 0), REGTRACK_INVALID_HANDLE, "0 is not");
    fails(regtrack_points_free(regtrack_points { id: u64::MAX }), REGTRACK_INVALID_HANDLE, "never created");
    // A batch's handle is not a point tracker's, and the other way round.
    let mut b = regtrack_batch::default();
    assert_eq!(unsafe { regtrack_batch_new(c"iclk/ssd".as_ptr(), &mut b) }, REGTRACK_OK);
    fails(regtrack_points_free(regtrack_points { id: b.id }), REGTRACK_INVALID_HANDLE, "of another kind");
    let q = points("klt");
    fails(regtrack_batch_free(regtrack_batch { id: q.id }), REGTRACK_INVALID_HANDLE, "patch batch");
    assert_eq!(regtrack_batch_free(b), REGTRACK_OK);
    fails(unsafe { regtrack_batch_count(b, &mut n) }, REGTRACK_INVALID_HANDLE, "patch batch");
    assert_eq!(regtrack_points_free(q), REGTRACK_OK);
}

#[test]
fn frames_with_bad_pointers_sizes_strides_and_pixels() {
    let p = points("klt");
    let img = frame(64, 48, 0.0);
    let im = image(&img, 64, 48);
    fails(unsafe { regtrack_points_next_frame(p, null()) }, REGTRACK_NULL_POINTER, "image is NULL");
    fails(
        unsafe { regtrack_points_next_frame(p, &regtrack_image { data: null(), ..im }) },
        REGTRACK_NULL_POINTER,
        "image->data",
    );
    fails(
        unsafe { regtrack_points_next_frame(p, &regtrack_image { width: 1, ..im }) },
        REGTRACK_INVALID_ARGUMENT,
        "at least 2x2",
    );
    fails(
        unsafe { regtrack_points_next_frame(p, &regtrack_image { height: 0, ..im }) },
        REGTRACK_INVALID_ARGUMENT,
        "at least 2x2",
    );
    fails(
        unsafe { regtrack_points_next_frame(p, &regtrack_image { stride: 63, ..im }) },
        REGTRACK_INVALID_ARGUMENT,
        "stride 63",
    );
    fails(
        unsafe { regtrack_points_next_frame(p, &regtrack_image { format: 7, ..im }) },
        REGTRACK_INVALID_ARGUMENT,
        "format 7",
    );
    fails(
        unsafe { regtrack_points_next_frame(p, &regtrack_image { stride: usize::MAX / 2, ..im }) },
        REGTRACK_INVALID_ARGUMENT,
        "does not fit",
    );
    // A float frame with a NaN pixel; a float frame with a padded, unaligned stride is fine.
    let mut f: Vec<f32> = img.iter().map(|&v| f32::from(v)).collect();
    f[100] = f32::NAN;
    let fim = regtrack_image { data: f.as_ptr().cast(), width: 64, height: 48, stride: 256, format: REGTRACK_F32 };
    fails(unsafe { regtrack_points_next_frame(p, &fim) }, REGTRACK_INVALID_IMAGE, "NaN");
    let mut bytes = vec![0u8; 1 + 48 * 260];
    for y in 0..48 {
        for x in 0..64 {
            let v = f32::from(img[y * 64 + x]).to_ne_bytes();
            bytes[1 + y * 260 + 4 * x..][..4].copy_from_slice(&v);
        }
    }
    let odd =
        regtrack_image { data: bytes[1..].as_ptr().cast(), width: 64, height: 48, stride: 260, format: REGTRACK_F32 };
    assert_eq!(unsafe { regtrack_points_next_frame(p, &odd) }, REGTRACK_OK, "{}", last_error());
    // Another size than the current frame: an error, and the next right-sized frame tracks.
    let small = frame(32, 24, 0.0);
    fails(unsafe { regtrack_points_next_frame(p, &image(&small, 32, 24)) }, REGTRACK_INVALID_IMAGE, "32x24");
    assert_eq!(unsafe { regtrack_points_next_frame(p, &im) }, REGTRACK_OK);
    assert_eq!(regtrack_points_free(p), REGTRACK_OK);
}

#[test]
fn points_in_the_wrong_order_off_the_image_and_short_buffers() {
    let p = points("klt,window=11,levels=2");
    let xy = [30.0, 20.0, 40.0, 25.0];
    let mut first = 99;
    fails(unsafe { regtrack_points_add(p, xy.as_ptr(), 2, &mut first) }, REGTRACK_NO_FRAME, "not been initialised");
    fails(unsafe { regtrack_points_detect(p, 10, 5.0, null_mut(), null_mut()) }, REGTRACK_NO_FRAME, "initialised");
    let img = frame(64, 48, 0.0);
    assert_eq!(unsafe { regtrack_points_next_frame(p, &image(&img, 64, 48)) }, REGTRACK_OK);
    fails(unsafe { regtrack_points_add(p, null(), 2, &mut first) }, REGTRACK_NULL_POINTER, "xy is NULL");
    fails(
        unsafe { regtrack_points_add(p, xy.as_ptr(), usize::MAX, &mut first) },
        REGTRACK_INVALID_ARGUMENT,
        "too large",
    );
    let off = [30.0, 20.0, 64.5, 3.0];
    fails(unsafe { regtrack_points_add(p, off.as_ptr(), 2, &mut first) }, REGTRACK_INVALID_ARGUMENT, "point 1");
    let nan = [f64::NAN, 20.0];
    fails(unsafe { regtrack_points_add(p, nan.as_ptr(), 1, &mut first) }, REGTRACK_INVALID_ARGUMENT, "point 0");
    assert_eq!(first, 99);
    assert_eq!(unsafe { regtrack_points_add(p, xy.as_ptr(), 2, &mut first) }, REGTRACK_OK);
    assert_eq!(first, 0);
    assert_eq!(unsafe { regtrack_points_add(p, null(), 0, null_mut()) }, REGTRACK_OK, "adding nothing is fine");
    fails(regtrack_points_remove(p, 5), REGTRACK_UNKNOWN_ID, "unknown point id 5");
    fails(
        unsafe { regtrack_points_detect(p, 10, -1.0, null_mut(), null_mut()) },
        REGTRACK_INVALID_ARGUMENT,
        "min_distance -1",
    );
    // Live points: size query, short buffer, NULL out, NULL count.
    let mut n = 0;
    fails(unsafe { regtrack_points_live(p, null_mut(), 0, &mut n) }, REGTRACK_BUFFER_TOO_SMALL, "capacity 0");
    assert_eq!(n, 2);
    let mut live = [regtrack_point { id: 0, x: 0.0, y: 0.0 }; 2];
    fails(unsafe { regtrack_points_live(p, live.as_mut_ptr(), 1, &mut n) }, REGTRACK_BUFFER_TOO_SMALL, "capacity 1");
    fails(unsafe { regtrack_points_live(p, null_mut(), 5, &mut n) }, REGTRACK_NULL_POINTER, "out is NULL");
    fails(unsafe { regtrack_points_live(p, live.as_mut_ptr(), 2, null_mut()) }, REGTRACK_NULL_POINTER, "count is NULL");
    assert_eq!(unsafe { regtrack_points_live(p, live.as_mut_ptr(), 2, &mut n) }, REGTRACK_OK);
    assert_eq!(live[1], regtrack_point { id: 1, x: 40.0, y: 25.0 });
    // Before a second frame the last update is empty; after one it has both points.
    assert_eq!(unsafe { regtrack_points_results(p, null_mut(), 0, &mut n) }, REGTRACK_OK);
    assert_eq!(n, 0);
    let moved = frame(64, 48, 1.0);
    assert_eq!(unsafe { regtrack_points_next_frame(p, &image(&moved, 64, 48)) }, REGTRACK_OK);
    let mut res = vec![unsafe { std::mem::zeroed::<regtrack_point_result>() }; 4];
    assert_eq!(unsafe { regtrack_points_results(p, res.as_mut_ptr(), 4, &mut n) }, REGTRACK_OK);
    assert_eq!(n, 2);
    assert_eq!(res[0].status, regtrack_point_status::REGTRACK_POINT_CONVERGED, "{:?}", res[0]);
    assert!((res[0].x - 31.0).abs() < 0.05 && (res[0].y - 20.0).abs() < 0.05, "{:?}", res[0]);
    assert_eq!(regtrack_points_free(p), REGTRACK_OK);
}

#[test]
fn patches_with_bad_corners() {
    let mut b = regtrack_batch::default();
    assert_eq!(unsafe { regtrack_batch_new(c"esm/ssd/homography".as_ptr(), &mut b) }, REGTRACK_OK);
    let square = [20.0, 10.0, 44.0, 10.0, 44.0, 34.0, 20.0, 34.0];
    let mut id = 77;
    fails(unsafe { regtrack_batch_add(b, square.as_ptr(), &mut id) }, REGTRACK_NO_FRAME, "initialised");
    let img = frame(64, 48, 0.0);
    assert_eq!(unsafe { regtrack_batch_next_frame(b, &image(&img, 64, 48)) }, REGTRACK_OK);
    fails(unsafe { regtrack_batch_add(b, null(), &mut id) }, REGTRACK_NULL_POINTER, "corners is NULL");
    let bowtie = [20.0, 10.0, 44.0, 34.0, 44.0, 10.0, 20.0, 34.0];
    fails(unsafe { regtrack_batch_add(b, bowtie.as_ptr(), &mut id) }, REGTRACK_INVALID_ARGUMENT, "degenerate");
    let outside = [50.0, 10.0, 74.0, 10.0, 74.0, 34.0, 50.0, 34.0];
    fails(unsafe { regtrack_batch_add(b, outside.as_ptr(), &mut id) }, REGTRACK_INVALID_ARGUMENT, "not inside");
    let nan = [f64::NAN, 10.0, 44.0, 10.0, 44.0, 34.0, 20.0, 34.0];
    fails(unsafe { regtrack_batch_add(b, nan.as_ptr(), &mut id) }, REGTRACK_INVALID_ARGUMENT, "quad");
    let flat = vec![90u8; 64 * 48];
    let mut fb = regtrack_batch::default();
    assert_eq!(unsafe { regtrack_batch_new(c"esm/ncc".as_ptr(), &mut fb) }, REGTRACK_OK);
    assert_eq!(unsafe { regtrack_batch_next_frame(fb, &image(&flat, 64, 48)) }, REGTRACK_OK);
    fails(unsafe { regtrack_batch_add(fb, square.as_ptr(), &mut id) }, REGTRACK_TEXTURELESS, "textureless");
    assert_eq!(regtrack_batch_free(fb), REGTRACK_OK);
    assert_eq!(id, 77);
    assert_eq!(unsafe { regtrack_batch_add(b, square.as_ptr(), &mut id) }, REGTRACK_OK);
    fails(unsafe { regtrack_batch_set_corners(b, 9, square.as_ptr()) }, REGTRACK_UNKNOWN_ID, "unknown patch id 9");
    fails(regtrack_batch_remove(b, 9), REGTRACK_UNKNOWN_ID, "patch id 9");
    let mut r = unsafe { std::mem::zeroed::<regtrack_patch_result>() };
    fails(unsafe { regtrack_batch_result(b, id, null_mut()) }, REGTRACK_NULL_POINTER, "out is NULL");
    let moved = frame(64, 48, 1.0);
    assert_eq!(unsafe { regtrack_batch_next_frame(b, &image(&moved, 64, 48)) }, REGTRACK_OK);
    assert_eq!(unsafe { regtrack_batch_result(b, id, &mut r) }, REGTRACK_OK);
    assert!(matches!(
        r.status,
        regtrack_patch_status::REGTRACK_PATCH_CONVERGED | regtrack_patch_status::REGTRACK_PATCH_MAX_ITERATIONS
    ));
    assert!((r.corners[0] - 21.0).abs() < 0.1 && (r.corners[1] - 10.0).abs() < 0.1, "{:?}", r.corners);
    let mut n = 0;
    fails(unsafe { regtrack_batch_results(b, &mut r, 0, &mut n) }, REGTRACK_BUFFER_TOO_SMALL, "capacity 0");
    assert_eq!(n, 1);
    assert_eq!(regtrack_batch_free(b), REGTRACK_OK);
}

#[test]
fn messages_are_per_thread_cut_safely_and_statuses_named() {
    let p = regtrack_points { id: 12345678 };
    fails(regtrack_points_free(p), REGTRACK_INVALID_HANDLE, "12345678");
    std::thread::spawn(|| assert_eq!(last_error(), "", "another thread's message is its own")).join().unwrap();
    // A short buffer gets a NUL-terminated prefix; the return value is the full length.
    let full = last_error();
    let mut buf = [1 as c_char; 8];
    assert_eq!(unsafe { regtrack_last_error(buf.as_mut_ptr(), 8) }, full.len());
    assert_eq!(unsafe { CStr::from_ptr(buf.as_ptr()) }.to_str().unwrap(), &full[..7]);
    for (s, name) in [
        (0, "REGTRACK_OK"),
        (8, "REGTRACK_BUFFER_TOO_SMALL"),
        (10, "REGTRACK_INTERNAL_ERROR"),
        (-1, "REGTRACK_UNKNOWN_STATUS"),
    ] {
        assert_eq!(unsafe { CStr::from_ptr(regtrack_status_name(s)) }.to_str().unwrap(), name);
    }
    let v = unsafe { CStr::from_ptr(regtrack_version()) }.to_str().unwrap();
    assert_eq!(v, env!("CARGO_PKG_VERSION"));
}

#[test]
fn one_handle_from_many_threads_and_a_free_while_in_use() {
    let p = points("klt,par=seq");
    let img = frame(96, 72, 0.0);
    assert_eq!(unsafe { regtrack_points_next_frame(p, &image(&img, 96, 72)) }, REGTRACK_OK);
    assert_eq!(unsafe { regtrack_points_detect(p, 40, 5.0, null_mut(), null_mut()) }, REGTRACK_OK);
    let threads: Vec<_> = (0..4)
        .map(|t| {
            std::thread::spawn(move || {
                let moved = frame(96, 72, 0.25 * t as f64);
                let mut statuses = Vec::new();
                for _ in 0..20 {
                    statuses.push(unsafe { regtrack_points_next_frame(p, &image(&moved, 96, 72)) });
                    if t == 3 {
                        statuses.push(regtrack_points_free(p));
                    }
                }
                statuses
            })
        })
        .collect();
    let all: Vec<regtrack_status> = threads.into_iter().flat_map(|t| t.join().unwrap()).collect();
    // Every call either ran or found the handle freed; exactly one free succeeded.
    assert!(all.iter().all(|s| matches!(s, REGTRACK_OK | REGTRACK_INVALID_HANDLE)), "{all:?}");
    assert!(all.contains(&REGTRACK_OK));
    fails(regtrack_points_free(p), REGTRACK_INVALID_HANDLE, "not a live");
}
