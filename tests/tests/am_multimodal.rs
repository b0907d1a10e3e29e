//! Non-monotone intensity changes (issue 15): every frame after the first is remapped by a
//! lookup table that is not monotone, a sine through 1.25 periods of the 8-bit range or the
//! fold `I' = |2 I − 255|`; the template (frame 1) is not. MI, which compares the joint
//! histogram only, keeps tracking; SSD and NCC, which assume a monotone (NCC: affine) relation,
//! cannot. Success rate at 2 px over the 7 fixture images, σ = 1-4 px, reset to the ground
//! truth every frame, 50×50, homography, LM. MI runs with 24 bins: with Table 8.5's 10 the
//! low-contrast rocket.jpg and clock_motion.png templates fill too few bins and MI reaches
//! 0.71 (ICLK and ESM, the fold). CCRE runs with Table 8.5's bins (12 ICLK, 16 ESM), with the
//! thesis's pre-seed of 10 (printed: 0.66-0.80, it fails on brick.png, rocket.jpg and
//! clock_motion.png) and with a pre-seed of 1, where ESM reaches 0.9 (asserted) and ICLK does not
//! (printed; clock_motion.png, whose object is nearly all above 127.5, stays near 0.15).
//! docs/RESULTS.md has every figure.
use rayon::prelude::*;
use regtrack::config::AmParams;
use regtrack::metrics::success_rate;
use regtrack::synth::{default_box, generate};
use regtrack::{AmKind, Par, Plane, SmKind, Tracker, TrackerConfig};
use regtrack_e2e::{fixture, frame, reset_error, FIXTURES};

const FRAMES_PER_SIGMA: usize = 15;
const BINS: usize = 24;

/// The two maps: the fold `|2 I − 255|`, and a smooth lookup table that breaks monotonicity
/// on every image, a sine through 1.25 periods over the 8-bit range.
fn remap(p: &Plane, map: Map) -> Plane {
    let f = |v: f32| match map {
        Map::Fold => (2.0 * v - 255.0).abs(),
        Map::Sine => 127.5 + 127.5 * (std::f32::consts::TAU * 1.25 * v / 255.0 + 0.7).sin(),
    };
    Plane::new(p.width(), p.height(), p.data().iter().map(|v| f(*v)).collect()).unwrap()
}

#[derive(Clone, Copy, Debug)]
enum Map {
    Fold,
    Sine,
}

/// The configurations: method, model and, for CCRE, the pre-seed.
const CONFIGS: [(SmKind, AmKind, f64); 8] = [
    (SmKind::Iclk, AmKind::Mi, 10.0),
    (SmKind::Esm, AmKind::Mi, 10.0),
    (SmKind::Iclk, AmKind::Ssd, 0.0),
    (SmKind::Iclk, AmKind::Ncc, 0.0),
    (SmKind::Iclk, AmKind::Ccre, 10.0),
    (SmKind::Esm, AmKind::Ccre, 10.0),
    (SmKind::Iclk, AmKind::Ccre, 1.0),
    (SmKind::Esm, AmKind::Ccre, 1.0),
];

/// Success rates at 2 px of [`CONFIGS`] on frames remapped by `map`.
fn success_rates(map: Map) -> Vec<f64> {
    let configs = CONFIGS;
    let errors: Vec<Vec<Vec<f64>>> = FIXTURES
        .par_iter()
        .enumerate()
        .map(|(i, name)| {
            let src = fixture(name);
            let object = default_box(src.width(), src.height());
            let mut errs = vec![Vec::new(); configs.len()];
            for sigma in 1..=4u64 {
                let seq =
                    generate(&src, &object, sigma as f64, FRAMES_PER_SIGMA + 1, 700 + 10 * i as u64 + sigma).unwrap();
                let f0 = frame(&seq.frames[0]);
                let frames: Vec<_> = seq.frames[1..].iter().map(|p| frame(&remap(p, map))).collect();
                for (c, &(sm, am, preseed)) in configs.iter().enumerate() {
                    let mut cfg = TrackerConfig { sm, am, lm: true, par: Par::Seq, ..Default::default() };
                    cfg.am_params = match am {
                        AmKind::Mi => Some(AmParams { bins: BINS, ..AmParams::thesis(am) }),
                        AmKind::Ccre => Some(AmParams { preseed, ..cfg.appearance_model().params }),
                        _ => None,
                    };
                    let mut t = Tracker::new(cfg).unwrap();
                    t.initialize(&f0, &object).unwrap();
                    for (f, gt) in frames.iter().zip(&seq.ground_truth[1..]) {
                        errs[c].push(reset_error(&mut t, f, gt));
                    }
                }
            }
            errs
        })
        .collect();
    let sr: Vec<f64> = (0..configs.len())
        .map(|c| success_rate(&errors.iter().flat_map(|e| e[c].iter().copied()).collect::<Vec<_>>(), 2.0))
        .collect();
    for (c, (sm, am, preseed)) in configs.iter().enumerate() {
        let seed = if *am == AmKind::Ccre { format!(" (pre-seed {preseed})") } else { String::new() };
        println!("{sm}+{am}+lm{seed} success rate at 2 px, {map:?} map: {:5.1}%", 100.0 * sr[c]);
        for (name, e) in FIXTURES.iter().zip(&errors) {
            println!("      {name:18} {:5.1}%", 100.0 * success_rate(&e[c], 2.0));
        }
    }
    sr
}

/// On the sine map, MI (ICLK and ESM) and ESM + CCRE (pre-seed 1) reach 0.9 and SSD and NCC
/// stay below 0.3.
#[test]
fn mi_and_ccre_track_through_a_non_monotone_intensity_map_where_ssd_and_ncc_fail() {
    let sr = success_rates(Map::Sine);
    assert!(sr[0] >= 0.9 && sr[1] >= 0.9, "MI: {:.3} (ICLK), {:.3} (ESM)", sr[0], sr[1]);
    assert!(sr[7] >= 0.9, "ESM + CCRE (pre-seed 1): {:.3}", sr[7]);
    assert!(sr[2] < 0.3 && sr[3] < 0.3, "SSD {:.3}, NCC {:.3}", sr[2], sr[3]);
}

/// The fold keeps clock_motion.png (whose object is nearly all brighter than 127.5) an affine
/// map, which NCC follows: NCC's rate is printed, MI's and ESM + CCRE's (pre-seed 1) asserted.
#[test]
fn mi_and_ccre_track_through_the_fold() {
    let sr = success_rates(Map::Fold);
    assert!(sr[0] >= 0.9 && sr[1] >= 0.9, "MI: {:.3} (ICLK), {:.3} (ESM)", sr[0], sr[1]);
    assert!(sr[7] >= 0.9, "ESM + CCRE (pre-seed 1): {:.3}", sr[7]);
    assert!(sr[2] < 0.3, "SSD {:.3}", sr[2]);
}
