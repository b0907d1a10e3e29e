//! The C ABI with fuzzed sizes, strides, pixel formats, handles and call orders: every call
//! returns a status code, never crashes; buffers are only read within what the image
//! descriptor claims and the fuzzer allocated.
#![no_main]
use libfuzzer_sys::fuzz_target;
use regtrack_c::*;

/// Reads little values off the input.
struct Bytes<'a>(&'a [u8]);

impl Bytes<'_> {
    fn u8(&mut self) -> u8 {
        let Some((&b, rest)) = self.0.split_first() else { return 0 };
        self.0 = rest;
        b
    }
    fn u16(&mut self) -> u16 {
        u16::from(self.u8()) | u16::from(self.u8()) << 8
    }
}

fuzz_target!(|data: &[u8]| {
    let mut b = Bytes(data);
    // A textured buffer (the input only salts it: its bytes go to the calls).
    let salt = b.u8();
    let pixels: Vec<u8> = (0..64 * 64 * 4)
        .map(|i: usize| {
            let (x, y) = ((i % 64) as f32, (i / 64) as f32);
            (128.0 + 90.0 * ((x * 0.4).sin() * (y * 0.3).cos())) as u8 ^ (salt & 7)
        })
        .collect();
    let mut points = regtrack_points { id: 0 };
    let config = c"klt,window=7,levels=2";
    let _ = unsafe { regtrack_points_new(config.as_ptr(), &mut points) };
    let mut batch = regtrack_batch { id: 0 };
    let _ = unsafe { regtrack_batch_new(c"iclk/ssd/translation,res=8".as_ptr(), &mut batch) };
    for _ in 0..8 {
        // An image descriptor whose claims stay inside `pixels` (the C caller's promise) or
        // break the rules the library checks (zero sizes, short strides, odd formats).
        let format = if b.u8() % 2 == 0 { REGTRACK_U8 } else { REGTRACK_F32 };
        let bpp = if format == REGTRACK_U8 { 1 } else { 4 };
        let (w, h) = (b.u8() as usize % 70, b.u8() as usize % 70);
        let stride = (b.u16() as usize) % 300;
        let fits = h == 0 || stride >= w * bpp && (h - 1) * stride + w * bpp <= pixels.len();
        let img = regtrack_image {
            data: if fits { pixels.as_ptr().cast() } else { std::ptr::null() },
            width: w as u32,
            height: h as u32,
            stride,
            format,
        };
        let op = b.u8();
        unsafe {
            match op % 17 {
                0 => {
                    let _ = regtrack_points_next_frame(points, &img);
                }
                1 => {
                    let (mut first, mut added) = (0, 0);
                    let _ = regtrack_points_detect(
                        points,
                        b.u8() as usize,
                        f64::from(b.u8()) / 16.0,
                        &mut first,
                        &mut added,
                    );
                }
                2 => {
                    let mut out = [regtrack_point { id: 0, x: 0.0, y: 0.0 }; 8];
                    let mut n = 0;
                    let _ = regtrack_points_live(points, out.as_mut_ptr(), b.u8() as usize % 9, &mut n);
                }
                3 => {
                    let _ = regtrack_batch_next_frame(batch, &img);
                }
                4 => {
                    let c: [f64; 8] = std::array::from_fn(|_| f64::from(b.u8()) - 10.0);
                    let mut id = 0;
                    let _ = regtrack_batch_add(batch, c.as_ptr(), &mut id);
                }
                5 => {
                    let _ = regtrack_points_remove(points, u64::from(b.u8()));
                }
                6 => {
                    // A made-up handle of either kind.
                    let fake = regtrack_points { id: u64::from(b.u16()) };
                    let _ = regtrack_points_next_frame(fake, &img);
                    let _ = regtrack_batch_free(regtrack_batch { id: u64::from(b.u16()) });
                }
                7 => {
                    // Any bar, in range or not (NaN when the byte is 255), on or off.
                    let v = b.u8();
                    let bar = if v == 255 { f64::NAN } else { f64::from(v) / 80.0 - 1.5 };
                    let _ = regtrack_batch_set_appearance_check(batch, i32::from(b.u8() % 2), bar);
                }
                9 => {
                    let _ = regtrack_batch_remove(batch, u64::from(b.u8() % 8));
                }
                10 => {
                    // Corners anywhere, NaN for the byte 255.
                    let c: [f64; 8] = std::array::from_fn(|_| match b.u8() {
                        255 => f64::NAN,
                        v => f64::from(v) - 10.0,
                    });
                    let _ = regtrack_batch_set_corners(batch, u64::from(b.u8() % 8), c.as_ptr());
                }
                11 => {
                    // Counts, into a place or NULL.
                    let mut n = 0;
                    let out: *mut usize = if b.u8() % 4 == 0 { std::ptr::null_mut() } else { &mut n };
                    let _ = regtrack_batch_count(batch, out);
                    let _ = regtrack_points_count(points, out);
                }
                12 => {
                    let mut r = std::mem::MaybeUninit::<regtrack_patch_result>::uninit();
                    let out = if b.u8() % 4 == 0 { std::ptr::null_mut() } else { r.as_mut_ptr() };
                    let _ = regtrack_batch_result(batch, u64::from(b.u8() % 8), out);
                }
                13 => {
                    // Every result, into room for up to 8 (the caller's promise) or NULL.
                    let mut out = [const { std::mem::MaybeUninit::<regtrack_patch_result>::uninit() }; 8];
                    let (cap, mut n) = (b.u8() as usize % 9, 0);
                    let ptr = if cap == 0 && b.u8() % 2 == 0 { std::ptr::null_mut() } else { out.as_mut_ptr().cast() };
                    let _ = regtrack_batch_results(batch, ptr, cap, &mut n);
                }
                14 => {
                    // Up to 4 points anywhere (NaN for 255), or NULL with none.
                    let n = b.u8() as usize % 5;
                    let xy: Vec<f64> = (0..2 * n)
                        .map(|_| match b.u8() {
                            255 => f64::NAN,
                            v => f64::from(v) / 3.0 - 4.0,
                        })
                        .collect();
                    let ptr = if n == 0 { std::ptr::null() } else { xy.as_ptr() };
                    let mut first = 0;
                    let _ = regtrack_points_add(points, ptr, n, &mut first);
                }
                15 => {
                    let mut out = [const { std::mem::MaybeUninit::<regtrack_point_result>::uninit() }; 8];
                    let (cap, mut n) = (b.u8() as usize % 9, 0);
                    let ptr = if cap == 0 && b.u8() % 2 == 0 { std::ptr::null_mut() } else { out.as_mut_ptr().cast() };
                    let _ = regtrack_points_results(points, ptr, cap, &mut n);
                }
                16 => {
                    // Any status value has a name; the version is a string.
                    let code = i32::from(b.u8()) - 20;
                    assert!(!regtrack_status_name(code).is_null() && !regtrack_version().is_null());
                }
                _ => {
                    let mut buf = [0 as std::ffi::c_char; 16];
                    let _ = regtrack_last_error(buf.as_mut_ptr(), b.u8() as usize % 17);
                }
            }
        }
    }
    let _ = regtrack_points_free(points);
    let _ = regtrack_batch_free(batch);
});
