//! The batch against an independent per-tracker reference: ICLK and FCLK with SSD on
//! homographies, written here in `f64` from the thesis's equations (§3.1, Eqs. 3.5-3.9) in
//! image coordinates, stepped one iteration at a time beside a `TrackerBatch` that runs one
//! iteration per update. Every tracker of the batch (several at once, one partly outside the
//! image, on both threading paths) must take the reference's step from where it is, to the
//! f32 kernels' rounding.
//!
//! The reference shares only the inputs with the engine: the smoothed frame and its gradient
//! planes (`Frame::image`, `Frame::gradients_of`), and the definitions the spec fixes: the
//! sampling grid (`linspace(−0.5, 0.5, res)`, row-major), bilinear sampling with its border
//! rule (the current frame only 3 px or more inside its edges, `Frame::exact_margin`), and the
//! initial grid → image map (the DLT of the unit square to the quad). Its own
//! parameterisation is the homography `I + Σ p_j E_j` on coordinates moved to the quad's
//! centroid and scaled to unit mean radius (`T`); the steps are the same warps.
use regtrack::geometry::{homography_from_quads, mat3_from_rows, project};
use regtrack::glam::{DMat3, DVec2, DVec3};
use regtrack::synth::warp_image;
use regtrack::{Frame, Par, Plane, Quad, SmKind, SsmKind, TrackerBatch, TrackerConfig};
use regtrack_e2e::{fixture, frame};

const RES: usize = 24;

/// Bilinear sampling by the spec's rule; `None` outside `[0, w−1] × [0, h−1]`.
fn bilinear(p: &Plane, x: f64, y: f64) -> Option<f64> {
    bilinear_inside(p, 0.0, x, y)
}

/// Bilinear sampling more than `margin` px inside the edges (`None` nearer them or outside).
fn bilinear_inside(p: &Plane, margin: f64, x: f64, y: f64) -> Option<f64> {
    let (w, h) = (p.width() as f64, p.height() as f64);
    if !(x >= margin && x <= w - 1.0 - margin && y >= margin && y <= h - 1.0 - margin) {
        return None;
    }
    let (x0, y0) = (x.floor().min(w - 2.0), y.floor().min(h - 2.0));
    let (fx, fy) = (x - x0, y - y0);
    let (i, j) = (x0 as usize, y0 as usize);
    let v = |a: usize, b: usize| p.at(a, b) as f64;
    let top = v(i, j) + fx * (v(i + 1, j) - v(i, j));
    let bot = v(i, j + 1) + fx * (v(i + 1, j + 1) - v(i, j + 1));
    Some(top + fy * (bot - top))
}

/// The grid points in the image at initialisation.
fn template_points(quad: &Quad) -> Vec<DVec2> {
    let b0 = homography_from_quads(&Quad::UNIT_SQUARE, quad).unwrap();
    let lin = |i: usize| -0.5 + i as f64 / (RES - 1) as f64;
    (0..RES * RES).map(|k| project(&b0, DVec2::new(lin(k % RES), lin(k / RES)))).collect()
}

/// `T`: the similarity moving `quad`'s centroid to 0 and its mean corner radius to 1, and its scale.
fn normalisation(quad: &Quad) -> (DMat3, f64) {
    let c = quad.0.iter().copied().sum::<DVec2>() / 4.0;
    let s = 4.0 / quad.0.iter().map(|p| p.distance(c)).sum::<f64>();
    (mat3_from_rows([s, 0.0, -s * c.x, 0.0, s, -s * c.y, 0.0, 0.0, 1.0]), s)
}

/// `∂w/∂p` of the homography `I + Σ p_j E_j` at `p = 0` at the point `u`: entries
/// `h00 h01 h02 h10 h11 h12 h20 h21`.
fn dw_dp(u: DVec2) -> [[f64; 8]; 2] {
    let (x, y) = (u.x, u.y);
    [[x, y, 1.0, 0.0, 0.0, 0.0, -x * x, -x * y], [0.0, 0.0, 0.0, x, y, 1.0, -x * y, -y * y]]
}

fn g_of(p: &[f64; 8]) -> DMat3 {
    mat3_from_rows([1.0 + p[0], p[1], p[2], p[3], 1.0 + p[4], p[5], p[6], p[7], 1.0])
}

/// `J_W(x)`: the Jacobian of the homography `w` at `x`.
fn jacobian(w: &DMat3, x: DVec2) -> [[f64; 2]; 2] {
    let q = *w * DVec3::new(x.x, x.y, 1.0);
    let (u, v, d) = (q.x / q.z, q.y / q.z, q.z);
    let h = |r: usize, c: usize| w.col(c)[r];
    [
        [(h(0, 0) - u * h(2, 0)) / d, (h(0, 1) - u * h(2, 1)) / d],
        [(h(1, 0) - v * h(2, 0)) / d, (h(1, 1) - v * h(2, 1)) / d],
    ]
}

/// Solves the 8 × 8 normal equations `A x = b` (Gaussian elimination with partial pivoting).
fn solve(mut a: [[f64; 8]; 8], mut b: [f64; 8]) -> [f64; 8] {
    for c in 0..8 {
        let p = (c..8).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs())).unwrap();
        a.swap(c, p);
        b.swap(c, p);
        let pivot = a[c];
        for r in c + 1..8 {
            let f = a[r][c] / pivot[c];
            a[r][c..].iter_mut().zip(&pivot[c..]).for_each(|(x, p)| *x -= f * p);
            b[r] -= f * b[c];
        }
    }
    let mut x = [0.0; 8];
    for r in (0..8).rev() {
        x[r] = (b[r] - (r + 1..8).map(|k| a[r][k] * x[k]).sum::<f64>()) / a[r][r];
    }
    x
}

/// One reference tracker: its template and where it is.
struct Reference {
    sm: SmKind,
    points: Vec<DVec2>,
    i0: Vec<f64>,
    /// `∇I_0 · ∂w/∂p` in `T`'s coordinates (ICLK's steepest-descent images).
    sd0: Vec<[f64; 8]>,
    t: DMat3,
    scale: f64,
}

impl Reference {
    fn new(sm: SmKind, f0: &Frame, quad: &Quad) -> Self {
        let (t, scale) = normalisation(quad);
        let points = template_points(quad);
        let (gx, gy) = f0.gradients_of(0);
        let i0 = points.iter().map(|p| bilinear(f0.image(), p.x, p.y).expect("the template is inside")).collect();
        let sd0 = points
            .iter()
            .map(|p| {
                let g = DVec2::new(bilinear(gx, p.x, p.y).unwrap(), bilinear(gy, p.x, p.y).unwrap()) / scale;
                let d = dw_dp(project(&t, *p));
                std::array::from_fn(|j| g.x * d[0][j] + g.y * d[1][j])
            })
            .collect();
        Self { sm, points, i0, sd0, t, scale }
    }

    /// The warp (template points → current frame) after one step from `w` on `f`.
    fn step(&self, w: &DMat3, f: &Frame) -> DMat3 {
        let (gx, gy) = f.gradients_of(0);
        let (mut a, mut b) = ([[0.0; 8]; 8], [0.0; 8]);
        for (k, p) in self.points.iter().enumerate() {
            let x = project(w, *p);
            let Some(it) = bilinear_inside(f.image(), f.exact_margin() as f64, x.x, x.y) else { continue };
            let r = it - self.i0[k];
            let sd = match self.sm {
                SmKind::Iclk => self.sd0[k],
                // ∇I_t(W x) J_W(x) T⁻¹ ∂w/∂p at T x.
                _ => {
                    let g = DVec2::new(bilinear(gx, x.x, x.y).unwrap(), bilinear(gy, x.x, x.y).unwrap());
                    let j = jacobian(w, *p);
                    let gj = DVec2::new(g.x * j[0][0] + g.y * j[1][0], g.x * j[0][1] + g.y * j[1][1]) / self.scale;
                    let d = dw_dp(project(&self.t, *p));
                    std::array::from_fn(|i| gj.x * d[0][i] + gj.y * d[1][i])
                }
            };
            for i in 0..8 {
                b[i] += sd[i] * r;
                for j in 0..8 {
                    a[i][j] += sd[i] * sd[j];
                }
            }
        }
        let dp = solve(a, b);
        let ti = self.t.inverse();
        match self.sm {
            // I_0(G(Δp) x) ≈ I_t(W x): W ← W ∘ G(Δp)⁻¹.
            SmKind::Iclk => *w * ti * g_of(&dp).inverse() * self.t,
            // I_t(W G(Δp) x) ≈ I_0(x): W ← W ∘ G(−Δp).
            _ => *w * ti * g_of(&dp.map(|v| -v)) * self.t,
        }
    }
}

#[test]
fn every_tracker_of_the_batch_takes_the_reference_step() {
    let src = fixture("camera.png");
    let f0 = frame(&src);
    let motion = mat3_from_rows([1.004, 0.006, 1.2, -0.005, 0.997, -0.9, 5e-6, -4e-6, 1.0]);
    let f1 = frame(&warp_image(&src, &motion));
    let quads = [
        Quad::from_rect(180.0, 200.0, 120.0, 110.0),
        // On the sky, and on the grass.
        Quad::from_rect(60.0, 60.0, 90.0, 100.0),
        Quad::from_rect(300.0, 330.0, 130.0, 100.0),
        Quad::from_flat([250.0, 80.0, 360.0, 95.0, 350.0, 190.0, 245.0, 170.0]),
        // Its right part leaves the current frame as it moves: the masked path.
        Quad::from_rect(415.0, 250.0, 90.0, 80.0),
    ];
    let mut worst = 0.0f64;
    for sm in [SmKind::Iclk, SmKind::Fclk] {
        for par in [Par::Seq, Par::Rayon] {
            let cfg = TrackerConfig {
                sm,
                ssm: SsmKind::Homography,
                res_x: RES,
                res_y: RES,
                max_iters: 1,
                par,
                ..Default::default()
            };
            let mut batch = TrackerBatch::new(cfg).unwrap();
            let ids: Vec<_> = quads.iter().map(|q| batch.add(&f0, q).unwrap()).collect();
            let refs: Vec<_> = quads.iter().map(|q| Reference::new(sm, &f0, q)).collect();
            for it in 0..15 {
                // Where each tracker is: the homography from its initial quad to its corners.
                let before: Vec<DMat3> = ids
                    .iter()
                    .zip(&quads)
                    .map(|(&id, q)| homography_from_quads(q, &batch.result(id).unwrap().corners).unwrap())
                    .collect();
                batch.update(&f1).unwrap();
                for (k, (&id, q)) in ids.iter().zip(&quads).enumerate() {
                    let r = *batch.result(id).unwrap();
                    assert!(r.status.is_ok(), "{sm} {par:?} tracker {k} iteration {it}: {:?}", r.status);
                    let want = refs[k].step(&before[k], &f1);
                    let want = Quad(q.0.map(|c| project(&want, c)));
                    let moved = r.corners.alignment_error(&Quad(q.0.map(|c| project(&before[k], c))));
                    let off = r.corners.alignment_error(&want);
                    worst = worst.max(off);
                    // The f32 kernels' rounding, against steps of up to a few pixels.
                    assert!(
                        off < 2e-3 * moved.max(1.0),
                        "{sm} {par:?} tracker {k} iteration {it}: {off} px from the reference (step {moved} px)"
                    );
                }
            }
            // And the trackers on texture converged where the motion puts them (to the
            // convergence tests' 0.1 px: resampling the warped frame moves the optimum by 0.07 px
            // here). Those on the sky and on the grass drift (0.6 and 7-9 px): the batch takes
            // the reference's steps there too.
            for (&id, q) in [ids[0], ids[3]].iter().zip([quads[0], quads[3]]) {
                let truth = Quad(q.0.map(|c| project(&motion, c)));
                let e = batch.result(id).unwrap().corners.alignment_error(&truth);
                assert!(e < 0.1, "{sm} {par:?}: {e} px from the truth after 15 iterations");
            }
        }
    }
    println!("largest distance from the reference step: {worst:.2e} px");
}
