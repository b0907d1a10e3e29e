//! A sum of models (`am::sum`): every quantity is its terms' added (the derivatives against
//! central differences are in `am::tests`, where the sums join the other models), its
//! maximum, likelihood and distance feature, and the errors.
use super::tests::{model, near, patch, sums, P};
use super::*;
use crate::rng::{gaussian, seeded};

#[test]
fn every_quantity_is_the_terms_added() {
    let mut rng = seeded(31);
    let dof = 3;
    for am in sums() {
        let [a, b] = am.sum_terms().unwrap();
        let i0 = patch(&mut rng);
        let it = near(&i0, &mut rng, 12.0);
        let j: Vec<f64> = (0..dof * P).map(|_| gaussian(&mut rng)).collect();
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * x.abs().max(y.abs()).max(1.0);
        let f = am.similarity(&i0, &it).unwrap();
        assert!(close(f, a.similarity(&i0, &it).unwrap() + b.similarity(&i0, &it).unwrap()), "{}", am.name());
        type Vector<'a> = dyn Fn(&Am, &mut [f64]) -> Result<()> + 'a;
        let vectors: [(&str, usize, &Vector<'_>); 4] = [
            ("df/dIt", P, &|m, o| m.df_dit(&i0, &it, o)),
            ("df/dI0", P, &|m, o| m.df_di0(&i0, &it, o)),
            ("curr H", dof * dof, &|m, o| m.curr_hessian(&i0, &it, &j, dof, o)),
            ("init H", dof * dof, &|m, o| m.init_hessian(&i0, &it, &j, dof, o)),
        ];
        for (what, n, each) in vectors {
            let (mut s, mut x, mut y) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            each(&am, &mut s).unwrap();
            each(&a, &mut x).unwrap();
            each(&b, &mut y).unwrap();
            for k in 0..n {
                assert!(close(s[k], x[k] + y[k]), "{} {what}[{k}]: {} vs {} + {}", am.name(), s[k], x[k], y[k]);
            }
        }
        assert_eq!(am.is_symmetric(), a.is_symmetric() && b.is_symmetric(), "{}", am.name());
        let fs = am.f_star(P);
        assert!(fs.is_nan() == (a.f_star(P).is_nan() || b.f_star(P).is_nan()), "{}: f* {fs}", am.name());
    }
}

#[test]
fn the_maximum_likelihood_and_distance_of_ssd_plus_ncc() {
    let mut rng = seeded(32);
    let (ssd, ncc) = (model(AmKind::Ssd), model(AmKind::Ncc));
    let am = Am::sum(ssd, ncc).unwrap();
    assert_eq!(am.name(), "ssd+ncc");
    let i0 = patch(&mut rng);
    let fs = am.similarity(&i0, &i0).unwrap();
    assert!((fs - am.f_star(P)).abs() < 1e-12 && (fs - 1.0).abs() < 1e-12, "f(I0, I0) = {fs}");
    for _ in 0..20 {
        let it = near(&i0, &mut rng, 5.0);
        assert!(am.similarity(&i0, &it).unwrap() < fs);
        // The likelihood: the mean of the terms', each from its own f (a sum's f alone does
        // not give it).
        let l = am.likelihood_of(&i0, &it).unwrap();
        let (ls, ln) = (ssd.likelihood_of(&i0, &it).unwrap(), ncc.likelihood_of(&i0, &it).unwrap());
        assert!((l - 0.5 * (ls + ln)).abs() < 1e-15 && l < 1.0 && l > 0.0, "L {l} of {ls}, {ln}");
        // The distance feature: the terms' one after the other; the distance their sum,
        // SSD's −2 f and NCC's −f.
        let (mut fa, mut fb) = (vec![0.0; 2 * P], vec![0.0; 2 * P]);
        assert_eq!(am.dist_feature_len(P), 2 * P);
        am.dist_feature(&i0, &mut fa).unwrap();
        am.dist_feature(&it, &mut fb).unwrap();
        let want = -2.0 * ssd.similarity(&i0, &it).unwrap() - ncc.similarity(&i0, &it).unwrap();
        let d = am.distance(&fa, &fb);
        assert!((d - want).abs() < 1e-9 * want.abs(), "distance {d} vs {want}");
    }
    assert!((am.likelihood_of(&i0, &i0).unwrap() - 1.0).abs() < 1e-12);
    assert!(am.likelihood(fs, P).is_nan(), "a sum's likelihood needs its terms' f");
}

#[test]
fn sums_of_sums_and_sums_without_terms_are_errors() {
    let s = Am::sum(model(AmKind::Ssd), model(AmKind::Mi)).unwrap();
    let e = Am::sum(s, model(AmKind::Ncc)).unwrap_err().to_string();
    assert!(e.contains("neither of them a sum"), "{e}");
    let bare = Am::new(AmKind::Sum);
    let i = vec![100.0; P];
    let e = bare.similarity(&i, &i).unwrap_err().to_string();
    assert!(e.contains("without its terms"), "{e}");
    assert!(bare.f_star(P).is_nan());
    // A sum keeps its terms' constants and grid.
    let mut t = s;
    t.set_grid((7, 9));
    assert!(t.parts().all(|m| m.params.grid == (7, 9)));
    assert_eq!(t.parts().map(|m| m.params.bins).collect::<Vec<_>>(), vec![64, 10]);
}
