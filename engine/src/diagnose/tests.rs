//! Diagnoses on a real image and a known warp of it.
use super::*;
use crate::am::AmKind;
use crate::error::Result;
use crate::geometry::{mat3_from_rows, Quad};
use crate::image::{load_gray, Frame};
use crate::spec::TrackerSpec;
use crate::ssm::SsmKind;
use crate::synth::warp_image;

/// camera.png and a view of it under a mild homography, with the quads of the same object.
fn frames() -> (Frame, Quad, Frame, Quad) {
    let src =
        load_gray(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/images/camera.png")).unwrap();
    let g = mat3_from_rows([1.02, 0.03, -4.0, -0.02, 0.99, 3.0, 2e-5, -1e-5, 1.0]);
    let quad = Quad::from_rect(150.0, 120.0, 120.0, 100.0);
    let cur = warp_image(&src, &g);
    (Frame::new(&src, None), quad, Frame::new(&cur, None), quad.warped(&g))
}

/// Every model, configured as `fclk/AM/SSM,res=30` configures it, and a few sums.
fn models() -> Vec<String> {
    let mut m: Vec<String> = AmKind::ALL.iter().map(|k| k.name().to_string()).collect();
    m.extend(["ncc+mi", "ssd+zncc", "ssim+ccre", "kld+lkld"].map(String::from));
    m
}

fn pair_report(am: &str, ssm: SsmKind, f: &(Frame, Quad, Frame, Quad), opts: &DiagnoseOptions) -> Result<Report> {
    // (LKLD's default 8 x 8 windows, 6 points apart, need a grid of 50.)
    let res = if am.contains("lkld") { 50 } else { 30 };
    let spec: TrackerSpec = format!("fclk/{am}/{ssm},res={res}").parse().map_err(crate::Error::Config)?;
    let pair = Pair::new(&spec.config.appearance_model(), ssm, (res, res), &f.0, &f.1, &f.2, &f.3)?;
    diagnose(&pair, opts)
}

#[test]
fn every_am_and_ssm_passes_its_exact_checks() {
    let f = frames();
    let opts = DiagnoseOptions { samples: 3, ..DiagnoseOptions::default() };
    let mut worst = [0.0f64; 4];
    for am in models() {
        for ssm in SsmKind::ALL {
            let r = pair_report(&am, ssm, &f, &opts).unwrap();
            println!("{r}");
            assert_eq!(r.surfaces.len(), ssm.dof());
            assert!(r.flagged().next().is_none(), "{r}");
            for (w, c) in worst.iter_mut().zip(&r.checks) {
                if c.exact {
                    *w = w.max(c.error);
                }
            }
        }
    }
    println!("worst exact errors: {worst:?}");
}

/// A side with a deliberate error in one derivative.
struct Wrong<'s> {
    inner: &'s dyn Differentiable,
    fault: Fault,
}

#[derive(Clone, Copy, Debug)]
enum Fault {
    /// The largest gradient entry 1 % off.
    GradientScaled,
    /// Two parameters' gradient entries exchanged (an SSM Jacobian with columns out of order).
    GradientSwapped,
    /// The Hessian's diagonal 2 % short.
    HessianDiagonal,
}

impl Differentiable for Wrong<'_> {
    fn dof(&self) -> usize {
        self.inner.dof()
    }
    fn f(&self, p: &[f64]) -> Result<f64> {
        self.inner.f(p)
    }
    fn gradient(&self, p: &[f64], out: &mut [f64]) -> Result<()> {
        self.inner.gradient(p, out)?;
        match self.fault {
            Fault::GradientScaled => {
                let k = (0..out.len()).max_by(|&a, &b| out[a].abs().total_cmp(&out[b].abs())).unwrap();
                out[k] *= 1.01;
            }
            Fault::GradientSwapped => out.swap(0, 1),
            Fault::HessianDiagonal => {}
        }
        Ok(())
    }
    fn hessian(&self, p: &[f64], out: &mut [f64]) -> Result<()> {
        self.inner.hessian(p, out)?;
        if let Fault::HessianDiagonal = self.fault {
            let n = self.dof();
            (0..n).for_each(|i| out[i * n + i] *= 0.98);
        }
        Ok(())
    }
}

#[test]
fn the_report_flags_a_wrong_derivative() {
    let f = frames();
    let opts = DiagnoseOptions { samples: 5, ..DiagnoseOptions::default() };
    for (am, ssm) in [("ssd", SsmKind::Homography), ("mi", SsmKind::Affine), ("ncc", SsmKind::Sl3)] {
        let spec: TrackerSpec = format!("fclk/{am}/{ssm},res=30").parse().unwrap();
        let pair = Pair::new(&spec.config.appearance_model(), ssm, (30, 30), &f.0, &f.1, &f.2, &f.3).unwrap();
        let (cur, tpl) =
            (pair.side(Varying::Current, Sampling::Spline), pair.side(Varying::Template, Sampling::Spline));
        let right = diagnose_sides(&pair, &opts, &cur, &tpl).unwrap();
        assert_eq!(right, diagnose(&pair, &opts).unwrap());
        assert!(right.flagged().next().is_none(), "{right}");
        for fault in [Fault::GradientScaled, Fault::GradientSwapped, Fault::HessianDiagonal] {
            // On either side: the current image's (forward methods) or the template's (ICLK).
            let wrong_cur = Wrong { inner: &cur, fault };
            let r = diagnose_sides(&pair, &opts, &wrong_cur, &tpl).unwrap();
            let flagged: Vec<&str> = r.flagged().map(|c| c.name.as_str()).collect();
            let want = match fault {
                Fault::HessianDiagonal => "Hessian, current image, with the second-order term",
                _ => "gradient, current image (FALK, IALK, FCLK, ESM)",
            };
            assert_eq!(flagged, [want], "{am} {ssm} {fault:?}:\n{r}");
            assert!(r.to_string().contains("FLAGGED"));
            let wrong_tpl = Wrong { inner: &tpl, fault };
            let r = diagnose_sides(&pair, &opts, &cur, &wrong_tpl).unwrap();
            let flagged: Vec<&str> = r.flagged().map(|c| c.name.as_str()).collect();
            let want = match fault {
                Fault::HessianDiagonal => "Hessian, template, with the second-order term",
                _ => "gradient, template (ICLK)",
            };
            assert_eq!(flagged, [want], "{am} {ssm} {fault:?} on the template:\n{r}");
            if !matches!(fault, Fault::HessianDiagonal) {
                // The surfaces draw the wrong gradient beside the differences of f.
                let rs = diagnose_sides(&pair, &opts, &wrong_cur, &tpl).unwrap();
                let off = rs.surfaces.iter().any(|s| {
                    s.gradient.iter().zip(&s.gradient_numerical).any(|(a, n)| (a - n).abs() > 1e-3 * n.abs().max(1e-9))
                });
                assert!(off, "{am} {ssm} {fault:?}: the plotted gradient follows the differences");
            }
        }
    }
}

#[test]
fn bad_input_is_an_error() {
    let (f0, q0, f1, q1) = frames();
    let am = crate::am::Am::new(AmKind::Ssd);
    // A quad that does not fit, or is degenerate.
    let off = Quad::from_rect(-20.0, 10.0, 80.0, 60.0);
    let e = Pair::new(&am, SsmKind::Homography, (20, 20), &f0, &off, &f1, &q1).unwrap_err();
    assert!(e.to_string().contains("off the"), "{e}");
    let flat = Quad::from_flat([0.0, 0.0, 10.0, 0.0, 20.0, 0.0, 30.0, 0.0]);
    assert!(Pair::new(&am, SsmKind::Homography, (20, 20), &f0, &flat, &f1, &q1).is_err());
    // A surface that leaves the image is an error naming the point, not a wrong curve.
    let edge = Quad::from_rect(2.0, 2.0, 60.0, 60.0);
    let pair = Pair::new(&am, SsmKind::Translation, (20, 20), &f0, &edge, &f0, &edge).unwrap();
    let e = diagnose(&pair, &DiagnoseOptions { range_px: 10.0, samples: 3, ..DiagnoseOptions::default() }).unwrap_err();
    assert!(e.to_string().contains("narrow the range"), "{e}");
    assert!(diagnose(&pair, &DiagnoseOptions { range_px: 1.0, samples: 3, ..DiagnoseOptions::default() }).is_ok());
    // Colour frames are refused.
    let rgb = Frame::new_rgb(&[f0.image().clone(), f0.image().clone(), f0.image().clone()], None).unwrap();
    assert!(Pair::new(&am, SsmKind::Translation, (20, 20), &rgb, &q0, &f1, &q1).is_err());
}
