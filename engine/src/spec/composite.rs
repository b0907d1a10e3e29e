//! The composite part of the tracker-spec grammar (thesis §4.3, §7.1; spec `search-methods.md`
//! §5, §6): grids, cascades, parallel trackers and the `lmes` / `rklt` presets, written as
//! one string and printed back in a canonical form ([`LayerConfig`]'s `FromStr` and `Display`).
//!
//! ```text
//! spec      := parallel
//! parallel  := cascade ( '|' cascade )*          two or more: a parallel tracker
//! cascade   := item ( '+' item )*                two or more: a cascade (feedback on)
//! item      := '(' parallel ')' [ ',' options ]  the options of that cascade / parallel tracker
//!            | 'lmes' [ ',' options ] | 'rklt' [ ',' options ]
//!            | 'grid' [ '/' SSM ] [ ',' options ]
//!            | 'pf' [ '/' AM [ '/' SSM ] ] [ ',' options ]   a particle filter (crate::stochastic)
//!            | 'nn' [ '/' AM [ '/' SSM ] ] [ ',' options ]   a nearest-neighbour tracker
//!            | ( 'pffc' | 'nnic' | 'nn3' | 'nn3ic' | 'pf3' ) [ '/' AM ] [ ',' options ]
//!            | SM/AM[/SSM][,options]              a template tracker (crate::spec::TrackerSpec)
//! ```
//! `+` binds tighter than `|`; a `+` before an appearance model's name continues a sum of models
//! (`esm/ssd+ncc + iclk/ssd` is a cascade of two layers, the first on `ssd+ncc`). Options:
//!
//! * grid: `est=ransac|lms|lmeds|ls`, `thresh=PX` (RANSAC, 5), `est-iters=N` (1000),
//!   `refine=0|1` (1), `grid=CxR` or `grid=N` (10x10), `patch=PX` (25),
//!   `sub=klt` or `sub=SM/AM[;option...]` (a translation patch tracker, options separated by
//!   `;`), `levels=N`, `klt-iters=N`, `klt-eps=PX`, `min-eigen=X`, `share=N` (the `klt` sub-tracker's),
//!   `fb` or `fb=PX` (forward-backward filter, 1 px), `min-inliers=F` (0.1), `seed=N`,
//!   `radius=PX` or `radius=off` (the `klt` pyramid built only within this motion, 64);
//! * pf: `particles=N` (500), `sampler=nhom-mix|nhom1..5|nsl3-mix|nsl31..5` (`nhom-mix`;
//!   `nsl3-mix` with SL3), `ar=A` (0.5), `resampling=multinomial|residual`, `estimate=max|mean`,
//!   `seed=N` (0), `res=N` (50);
//! * nn: `samples=N` (2000), `sampler=nhom1..5|nhom-mix` (`nhom4`), `index=exact|kdt|hkmt|gnn`
//!   (`hkmt`) and its parameters: `checks=N` (kdt 16, hkmt 64), `branching=N` (32),
//!   `iterations=N` (11), `degree=N` (250), `steps=N` (10); `seed=N` (0), `res=N` (50);
//! * the stochastic presets (`pffc`: PF + FCLK; `nnic`: NN + ICLK; `nn3`, `nn3ic`, `pf3`: three
//!   layers on `N_hom(4)`, `N_hom(2)`, `N_hom(1)`, + ICLK for `nn3ic`) take an AM (`nnic/mi`) and
//!   the cascade's options; they print back as the cascade they stand for;
//! * cascade: `reject=PX` or `reject=off` (off; 15 in the presets), `feedback=0|1` (1),
//!   `reinit` or `reinit=PX` (failure detection with re-initialisation, a failure beyond 1 px
//!   alignment error between layers; off), `reinit-frames=N` (frames kept, 1);
//! * parallel: `combine=mean|median`, `max-spread=PX` (off), `feedback=0|1` (0);
//! * a preset (`lmes`: LMS grid + ESM/NCC; `rklt`: RANSAC grid + ICLK/SSD) takes the cascade's
//!   options, the grid's (they go to its first layer) and `spi` (its template layer masks the
//!   grid's outlier cells).
//!
//! Examples: `lmes`, `lmes,spi`, `grid/affine,est=lms,grid=8x8 + esm/ncc`,
//! `(grid,est=lms + iclk/ssd),reject=10`, `(iclk/ssd | fclk/ssd | esm/ssd),combine=median`,
//! `iclk/ssd,pyramid=4 + esm/ncc`.
use std::fmt;
use std::str::FromStr;

use super::TrackerSpec;
use crate::composite::{CascadeConfig, Combine, GridConfig, LayerConfig, ParallelConfig, Reinit, SubTracker};
use crate::config::{Am, AmKind, TrackerConfig};
use crate::ssm::SsmKind;
use crate::stochastic::{NnConfig, NnIndex, PfConfig, PfEstimate};

/// What an option setter made of a key.
enum Taken {
    /// The key is this component's and its value was applied.
    Yes,
    /// Not this component's key.
    No,
}

type Res<T> = std::result::Result<T, String>;

/// Splits `s` at the top-level (outside parentheses) occurrences of `sep`.
fn split_top(s: &str, sep: char) -> Res<Vec<&str>> {
    let (mut depth, mut start, mut parts) = (0i32, 0, Vec::new());
    for (i, ch) in s.char_indices() {
        match ch {
            '(' => depth += 1,
            ')' => {
                depth -= 1;
                if depth < 0 {
                    return Err(format!("'{s}': a ')' without its '('"));
                }
            }
            // (`ssd+ncc`: a `+` before an appearance model's name continues a sum of models,
            // since no SM, composite or preset is named like one.)
            c if c == sep && depth == 0 && !(sep == '+' && continues_am(&s[i + 1..])) => {
                parts.push(&s[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    if depth != 0 {
        return Err(format!("'{s}': a '(' without its ')'"));
    }
    parts.push(&s[start..]);
    Ok(parts)
}

/// Whether `rest`, the text after a `+`, starts with an appearance model's name (the second
/// term of a sum, `esm/ssd+ncc`), not a cascade's next layer.
fn continues_am(rest: &str) -> bool {
    let rest = rest.trim_start();
    let word = rest.split(|c: char| !c.is_ascii_alphanumeric()).next().unwrap_or_default();
    word.parse::<crate::config::AmKind>().is_ok()
}

/// The configuration of a stochastic layer `NAME[/AM[/SSM]]` (SSD and the homography by
/// default; the AM may be a sum, each term with `new`'s constants for it).
fn stochastic<C>(
    name: &str,
    head: &str,
    new: impl Fn(AmKind, SsmKind) -> C,
    with_am: impl Fn(C, Am) -> C,
    am_of: impl Fn(&C) -> &Am,
) -> Res<C> {
    let names: Vec<&str> = head.split('/').map(str::trim).collect();
    if names.len() > 3 || names.iter().any(|n| n.is_empty()) {
        return Err(format!("'{head}': expected {name}, {name}/AM or {name}/AM/SSM"));
    }
    let ssm: SsmKind = names.get(2).map_or(Ok(SsmKind::Homography), |s| s.parse())?;
    let (am, terms) = crate::spec::parse_am(names.get(1).copied().unwrap_or("ssd"))?;
    Ok(match terms {
        None => new(am, ssm),
        Some([a, b]) => {
            let (ca, cb) = (new(a.am, ssm), new(b.am, ssm));
            let sum = Am::sum(*am_of(&ca), *am_of(&cb)).map_err(|e| e.to_string())?;
            with_am(ca, sum)
        }
    })
}

/// A particle filter `pf[/AM[/SSM]]` with its options.
fn particle(head: &str, opts: &[(String, Option<String>)]) -> Res<PfConfig> {
    let mut c = stochastic("pf", head, PfConfig::new, |c, am| PfConfig { am, ..c }, |c| &c.am)?;
    for (k, v) in opts {
        match k.as_str() {
            "particles" => c.particles = num(k, need(k, v)?)?,
            "sampler" => c.sampler = need(k, v)?.parse()?,
            "ar" => c.ar = num(k, need(k, v)?)?,
            "resampling" => c.resampling = need(k, v)?.parse()?,
            "estimate" => {
                c.estimate = match need(k, v)?.to_ascii_lowercase().as_str() {
                    "max" | "max-weight" => PfEstimate::MaxWeight,
                    "mean" => PfEstimate::Mean,
                    o => return Err(format!("option 'estimate': '{o}' (expected max or mean)")),
                }
            }
            "seed" => c.seed = num(k, need(k, v)?)?,
            "res" => (c.res_x, c.res_y) = (num(k, need(k, v)?)?, num(k, need(k, v)?)?),
            _ => {
                return Err(format!(
                    "pf: unknown option '{k}' (expected particles, sampler, ar, resampling, estimate, seed, res)"
                ))
            }
        }
    }
    Ok(c)
}

/// A particle filter's options that differ from `PfConfig::new`'s for its AM and SSM.
fn particle_options(c: &PfConfig) -> Vec<String> {
    let d = PfConfig::new(if c.am.kind == AmKind::Sum { AmKind::Ssd } else { c.am.kind }, c.ssm);
    let mut o = Vec::new();
    if c.particles != d.particles {
        o.push(format!("particles={}", c.particles));
    }
    if c.sampler != d.sampler {
        o.push(format!("sampler={}", c.sampler));
    }
    if c.ar != d.ar {
        o.push(format!("ar={}", c.ar));
    }
    if c.resampling != d.resampling {
        o.push(format!("resampling={}", c.resampling));
    }
    if c.estimate != d.estimate {
        o.push("estimate=mean".into());
    }
    if c.seed != d.seed {
        o.push(format!("seed={}", c.seed));
    }
    if (c.res_x, c.res_y) != (d.res_x, d.res_y) {
        o.push(format!("res={}", c.res_x));
    }
    o
}

/// A nearest-neighbour tracker `nn[/AM[/SSM]]` with its options.
fn nearest(head: &str, opts: &[(String, Option<String>)]) -> Res<NnConfig> {
    let mut c = stochastic("nn", head, NnConfig::new, |c, am| NnConfig { am, ..c }, |c| &c.am)?;
    // The index's parameters apply to the index chosen (in any order of the options).
    let index = opts.iter().find(|(k, _)| k == "index").map(|(k, v)| need(k, v).and_then(|v| v.parse()));
    if let Some(i) = index {
        c.index = i?;
    }
    let index_name = c.index.name();
    for (k, v) in opts {
        let wrong = || format!("nn: option '{k}' is not a parameter of the {index_name} index");
        match (k.as_str(), &mut c.index) {
            ("index", _) => {}
            ("samples", _) => c.samples = num(k, need(k, v)?)?,
            ("sampler", _) => c.sampler = need(k, v)?.parse()?,
            ("seed", _) => c.seed = num(k, need(k, v)?)?,
            ("res", _) => (c.res_x, c.res_y) = (num(k, need(k, v)?)?, num(k, need(k, v)?)?),
            ("checks", NnIndex::KdTree { checks } | NnIndex::KMeans { checks, .. }) => *checks = num(k, need(k, v)?)?,
            ("branching", NnIndex::KMeans { branching, .. }) => *branching = num(k, need(k, v)?)?,
            ("iterations", NnIndex::KMeans { iterations, .. }) => *iterations = num(k, need(k, v)?)?,
            ("degree", NnIndex::Gnn { degree, .. }) => *degree = num(k, need(k, v)?)?,
            ("steps", NnIndex::Gnn { steps, .. }) => *steps = num(k, need(k, v)?)?,
            ("checks" | "branching" | "iterations" | "degree" | "steps", _) => return Err(wrong()),
            _ => {
                return Err(format!(
                    "nn: unknown option '{k}' (expected samples, sampler, index, checks, branching, iterations, degree, steps, seed, res)"
                ))
            }
        }
    }
    Ok(c)
}

/// A nearest-neighbour tracker's options that differ from `NnConfig::new`'s.
fn nearest_options(c: &NnConfig) -> Vec<String> {
    let d = NnConfig::new(if c.am.kind == AmKind::Sum { AmKind::Ssd } else { c.am.kind }, c.ssm);
    let mut o = Vec::new();
    if c.samples != d.samples {
        o.push(format!("samples={}", c.samples));
    }
    if c.sampler != d.sampler {
        o.push(format!("sampler={}", c.sampler));
    }
    if c.index.name() != d.index.name() {
        o.push(format!("index={}", c.index));
    }
    {
        let default: NnIndex = c.index.name().parse().expect("a name parses");
        let pairs = |i: &NnIndex| -> Vec<(&'static str, usize)> {
            match *i {
                NnIndex::Exact => vec![],
                NnIndex::KdTree { checks } => vec![("checks", checks)],
                NnIndex::KMeans { branching, iterations, checks } => {
                    vec![("branching", branching), ("iterations", iterations), ("checks", checks)]
                }
                NnIndex::Gnn { degree, steps } => vec![("degree", degree), ("steps", steps)],
            }
        };
        for ((k, v), (_, dv)) in pairs(&c.index).into_iter().zip(pairs(&default)) {
            if v != dv {
                o.push(format!("{k}={v}"));
            }
        }
    }
    if c.seed != d.seed {
        o.push(format!("seed={}", c.seed));
    }
    if (c.res_x, c.res_y) != (d.res_x, d.res_y) {
        o.push(format!("res={}", c.res_x));
    }
    o
}

/// `key[=value]` options separated by commas; a key may appear once.
fn options(list: &str) -> Res<Vec<(String, Option<String>)>> {
    let mut out: Vec<(String, Option<String>)> = Vec::new();
    for opt in list.split(',').map(str::trim).filter(|o| !o.is_empty()) {
        let (k, v) = match opt.split_once('=') {
            Some((k, v)) => (k, Some(v.trim().to_string())),
            None => (opt, None),
        };
        let k = k.trim().to_ascii_lowercase().replace('_', "-");
        if out.iter().any(|(o, _)| *o == k) {
            return Err(format!("option '{k}' is given twice"));
        }
        out.push((k, v));
    }
    Ok(out)
}

fn need<'v>(key: &str, v: &'v Option<String>) -> Res<&'v str> {
    v.as_deref().ok_or_else(|| format!("option '{key}' needs a value ({key}=...)"))
}

fn num<T: FromStr>(key: &str, v: &str) -> Res<T> {
    v.parse().map_err(|_| format!("option '{key}': '{v}' is not a valid number"))
}

fn flag(key: &str, v: &Option<String>) -> Res<bool> {
    match v.as_deref().map(str::to_ascii_lowercase).as_deref() {
        None | Some("1" | "true" | "yes" | "on") => Ok(true),
        Some("0" | "false" | "no" | "off") => Ok(false),
        Some(o) => Err(format!("option '{key}': '{o}' is not true or false")),
    }
}

/// A positive number of pixels, or `off`.
fn pixels_or_off(key: &str, v: &Option<String>) -> Res<Option<f64>> {
    let v = need(key, v)?;
    if v.eq_ignore_ascii_case("off") || v.eq_ignore_ascii_case("none") {
        return Ok(None);
    }
    let x: f64 = num(key, v)?;
    if !(x.is_finite() && x > 0.0) {
        return Err(format!("option '{key}': {v} must be a positive number of pixels (or off)"));
    }
    Ok(Some(x))
}

/// The sub-tracker of `sub=SM/AM[;option...]`: a translation tracker.
fn sub_tracker(v: &str) -> Res<SubTracker> {
    if v.eq_ignore_ascii_case("klt") {
        return Ok(SubTracker::klt());
    }
    let mut parts = v.split(';');
    let head = parts.next().unwrap_or_default().trim();
    if head.split('/').count() != 2 {
        return Err(format!("sub={v}: expected klt or SM/AM (the sub-trackers track translation)"));
    }
    let text: Vec<&str> = std::iter::once(head).chain(parts).collect();
    let mut spec: TrackerSpec =
        format!("{}/translation,{}", text[0], text[1..].join(",")).parse().map_err(|e| format!("sub={v}: {e}"))?;
    if spec.pyramid.is_some() {
        return Err(format!("sub={v}: a grid's patch sub-trackers have no pyramid (use sub=klt)"));
    }
    // The sub-patch's size sets the sampling resolution.
    let d = TrackerConfig::default();
    (spec.config.res_x, spec.config.res_y) = (d.res_x, d.res_y);
    Ok(SubTracker::Patch(Box::new(spec.config)))
}

fn set_grid(g: &mut GridConfig, key: &str, v: &Option<String>) -> Res<Taken> {
    match key {
        "est" => g.estimator.method = need(key, v)?.parse()?,
        "thresh" => g.estimator.threshold = num(key, need(key, v)?)?,
        "est-iters" => g.estimator.max_iters = num(key, need(key, v)?)?,
        "refine" => g.estimator.refine = flag(key, v)?,
        "grid" => {
            let s = need(key, v)?.to_ascii_lowercase();
            (g.cols, g.rows) = match s.split_once('x') {
                Some((c, r)) => (num(key, c.trim())?, num(key, r.trim())?),
                None => {
                    let n = num(key, &s)?;
                    (n, n)
                }
            };
        }
        "patch" => g.patch = num(key, need(key, v)?)?,
        "sub" => g.sub = sub_tracker(need(key, v)?)?,
        "levels" | "klt-iters" | "klt-eps" | "min-eigen" | "share" => {
            let value = need(key, v)?;
            let SubTracker::Klt { levels, max_iters, epsilon, min_eigen, shared } = &mut g.sub else {
                return Err(format!("option '{key}' is the klt sub-tracker's; sub= names a patch tracker"));
            };
            match key {
                "levels" => *levels = num(key, value)?,
                "klt-iters" => *max_iters = num(key, value)?,
                "klt-eps" => *epsilon = num(key, value)?,
                "share" => *shared = num(key, value)?,
                _ => *min_eigen = num(key, value)?,
            }
        }
        "fb" => {
            g.fb = match v {
                None => Some(1.0),
                v => pixels_or_off(key, v)?,
            }
        }
        "min-inliers" => g.min_inlier_fraction = num(key, need(key, v)?)?,
        "radius" => g.radius = pixels_or_off(key, v)?,
        "seed" => g.seed = num(key, need(key, v)?)?,
        _ => return Ok(Taken::No),
    }
    Ok(Taken::Yes)
}

fn set_cascade(c: &mut CascadeConfig, key: &str, v: &Option<String>) -> Res<Taken> {
    match key {
        "reject" => c.reject = pixels_or_off(key, v)?,
        "feedback" => c.feedback = flag(key, v)?,
        "reinit" => {
            c.reinit = match v {
                None => Some(c.reinit.unwrap_or_default()),
                v => pixels_or_off(key, v)?.map(|threshold| Reinit { threshold, ..c.reinit.unwrap_or_default() }),
            }
        }
        "reinit-frames" => {
            let frames = num(key, need(key, v)?)?;
            c.reinit = Some(Reinit { frames, ..c.reinit.unwrap_or_default() });
        }
        _ => return Ok(Taken::No),
    }
    Ok(Taken::Yes)
}

fn set_parallel(p: &mut ParallelConfig, key: &str, v: &Option<String>) -> Res<Taken> {
    match key {
        "combine" => {
            p.combine = match need(key, v)?.to_ascii_lowercase().as_str() {
                "mean" => Combine::Mean,
                "median" => Combine::Median,
                o => return Err(format!("combine={o}: expected mean or median")),
            }
        }
        "max-spread" => p.max_spread = pixels_or_off(key, v)?,
        "feedback" => p.feedback = flag(key, v)?,
        _ => return Ok(Taken::No),
    }
    Ok(Taken::Yes)
}

/// The presets and the options they take: the cascade's, the grid's (first layer) and `spi`
/// (second layer).
fn preset(name: &str, opts: &[(String, Option<String>)]) -> Res<LayerConfig> {
    let mut c = if name == "lmes" { CascadeConfig::lmes() } else { CascadeConfig::rklt() };
    for (k, v) in opts {
        if let Taken::Yes = set_cascade(&mut c, k, v)? {
            continue;
        }
        if k == "spi" {
            if let LayerConfig::Template(t) = &mut c.layers[1] {
                t.spi = flag(k, v)?;
            }
            continue;
        }
        let LayerConfig::Grid(g) = &mut c.layers[0] else { unreachable!("the presets start with a grid") };
        if let Taken::No = set_grid(g, k, v)? {
            return Err(format!(
                "{name}: unknown option '{k}' (a cascade's reject, feedback, reinit, reinit-frames; spi; or a grid's est, thresh, grid, patch, sub, levels, fb, ...)"
            ));
        }
    }
    Ok(LayerConfig::Cascade(Box::new(c)))
}

/// The stochastic presets (thesis §4.3, §8.3, A.2.1, A.2.2), `NAME[/AM]` written out as the
/// cascade they stand for: `pffc` (PF + FCLK with LM), `nnic` (NN + ICLK with LM), `nn3` (three
/// NN layers on `N_hom(4)`, `N_hom(2)`, `N_hom(1)`, the 2,000 samples split evenly), `nn3ic`
/// (NN3 + ICLK with LM) and `pf3` (three PF layers on the same distributions, 500 particles
/// each). `None` for any other head.
fn stochastic_preset(head: &str) -> Option<String> {
    let (name, am) = head.split_once('/').unwrap_or((head, "ssd"));
    let nn3 = format!(
        "nn/{am},sampler=nhom4,samples=667 + nn/{am},sampler=nhom2,samples=667 + nn/{am},sampler=nhom1,samples=666"
    );
    Some(match name {
        "pffc" => format!("pf/{am} + fclk/{am},lm"),
        "nnic" => format!("nn/{am} + iclk/{am},lm"),
        "nn3" => nn3,
        "nn3ic" => format!("{nn3} + iclk/{am},lm"),
        "pf3" => format!("pf/{am},sampler=nhom4 + pf/{am},sampler=nhom2 + pf/{am},sampler=nhom1"),
        _ => return None,
    })
}

fn item(s: &str) -> Res<LayerConfig> {
    let s = s.trim();
    if s.is_empty() {
        return Err("an empty layer (two separators in a row, or one at an end)".into());
    }
    if let Some(inner) = s.strip_prefix('(') {
        // The matching parenthesis: the first place the depth returns to zero.
        let mut depth = 1;
        let close = inner
            .char_indices()
            .find(|&(_, ch)| {
                depth += match ch {
                    '(' => 1,
                    ')' => -1,
                    _ => 0,
                };
                depth == 0
            })
            .map(|(i, _)| i)
            .ok_or_else(|| format!("'{s}': a '(' without its ')'"))?;
        let mut cfg = expr(&inner[..close])?;
        let rest = inner[close + 1..].trim();
        if rest.is_empty() {
            return Ok(cfg);
        }
        let list = rest.strip_prefix(',').ok_or_else(|| format!("'{rest}' after ')': expected ,OPTION..."))?;
        for (k, v) in options(list)? {
            let taken = match &mut cfg {
                LayerConfig::Cascade(c) => set_cascade(c, &k, &v)?,
                LayerConfig::Parallel(p) => set_parallel(p, &k, &v)?,
                _ => return Err(format!("'{s}': options after ( ) are a cascade's or a parallel tracker's")),
            };
            if let Taken::No = taken {
                return Err(format!(
                    "unknown option '{k}' (a cascade takes reject, feedback, reinit, reinit-frames; a parallel tracker combine, max-spread, feedback)"
                ));
            }
        }
        validate(&cfg)?;
        return Ok(cfg);
    }
    let (head, list) = s.split_once(',').unwrap_or((s, ""));
    let head = head.trim().to_ascii_lowercase();
    let opts = options(list)?;
    if let Some(text) = stochastic_preset(&head) {
        let rest = if list.trim().is_empty() { String::new() } else { format!(",{list}") };
        return item(&format!("({text}){rest}"));
    }
    match head.as_str() {
        "lmes" | "rklt" => {
            let cfg = preset(&head, &opts)?;
            validate(&cfg)?;
            Ok(cfg)
        }
        h if h == "pf" || h.starts_with("pf/") => {
            let c = particle(h, &opts)?;
            c.validate().map_err(|e| e.to_string())?;
            Ok(LayerConfig::Particle(Box::new(c)))
        }
        h if h == "nn" || h.starts_with("nn/") => {
            let c = nearest(h, &opts)?;
            c.validate().map_err(|e| e.to_string())?;
            Ok(LayerConfig::Nearest(Box::new(c)))
        }
        h if h == "grid" || h.starts_with("grid/") => {
            let mut g = GridConfig::default();
            if let Some(ssm) = h.strip_prefix("grid/") {
                g.ssm = ssm.parse()?;
            }
            for (k, v) in &opts {
                if let Taken::No = set_grid(&mut g, k, v)? {
                    return Err(format!(
                        "grid: unknown option '{k}' (expected est, thresh, est-iters, refine, grid, patch, sub, levels, klt-iters, klt-eps, min-eigen, share, fb, min-inliers, seed, radius)"
                    ));
                }
            }
            g.validate().map_err(|e| e.to_string())?;
            Ok(LayerConfig::Grid(g))
        }
        _ => {
            let spec: TrackerSpec = s.parse()?;
            Ok(match spec.pyramid {
                Some(l) => LayerConfig::Pyramidal(spec.config, l),
                None => LayerConfig::Template(spec.config),
            })
        }
    }
}

fn validate(cfg: &LayerConfig) -> Res<()> {
    match cfg {
        LayerConfig::Cascade(c) => c.validate(),
        LayerConfig::Parallel(p) => p.validate(),
        _ => Ok(()),
    }
    .map_err(|e| e.to_string())
}

fn cascade(s: &str) -> Res<LayerConfig> {
    let parts = split_top(s, '+')?;
    if parts.len() == 1 {
        return item(parts[0]);
    }
    let layers = parts.into_iter().map(item).collect::<Res<Vec<_>>>()?;
    let cfg = LayerConfig::Cascade(Box::new(CascadeConfig::new(layers)));
    validate(&cfg)?;
    Ok(cfg)
}

fn expr(s: &str) -> Res<LayerConfig> {
    let parts = split_top(s, '|')?;
    if parts.len() == 1 {
        return cascade(parts[0]);
    }
    let members = parts.into_iter().map(cascade).collect::<Res<Vec<_>>>()?;
    let cfg = LayerConfig::Parallel(Box::new(ParallelConfig::new(members)));
    validate(&cfg)?;
    Ok(cfg)
}

impl FromStr for LayerConfig {
    type Err = String;
    /// Parses the grammar of the module doc and checks every part.
    fn from_str(s: &str) -> Res<Self> {
        expr(s)
    }
}

/// The grid's options that differ from `base`'s, in a fixed order.
fn grid_options(g: &GridConfig, base: &GridConfig) -> Vec<String> {
    let (e, be) = (&g.estimator, &base.estimator);
    let mut o = Vec::new();
    if e.method != be.method {
        o.push(format!("est={}", e.method));
    }
    if e.threshold != be.threshold {
        o.push(format!("thresh={}", e.threshold));
    }
    if e.max_iters != be.max_iters {
        o.push(format!("est-iters={}", e.max_iters));
    }
    if e.refine != be.refine {
        o.push(format!("refine={}", u8::from(e.refine)));
    }
    if (g.cols, g.rows) != (base.cols, base.rows) {
        o.push(format!("grid={}x{}", g.cols, g.rows));
    }
    if g.patch != base.patch {
        o.push(format!("patch={}", g.patch));
    }
    match &g.sub {
        SubTracker::Klt { levels, max_iters, epsilon, min_eigen, shared } => {
            let reference = match &base.sub {
                k @ SubTracker::Klt { .. } => k.clone(),
                SubTracker::Patch(_) => {
                    o.push("sub=klt".into());
                    SubTracker::klt()
                }
            };
            let SubTracker::Klt { levels: bl, max_iters: bi, epsilon: be, min_eigen: bm, shared: bs } = reference
            else {
                unreachable!("a klt reference")
            };
            for (name, differs, v) in [
                ("levels", *levels != bl, levels.to_string()),
                ("klt-iters", *max_iters != bi, max_iters.to_string()),
                ("klt-eps", *epsilon != be, epsilon.to_string()),
                ("min-eigen", *min_eigen != bm, min_eigen.to_string()),
                ("share", *shared != bs, shared.to_string()),
            ] {
                if differs {
                    o.push(format!("{name}={v}"));
                }
            }
        }
        SubTracker::Patch(c) if base.sub != g.sub => {
            let d = TrackerConfig::default();
            let c = TrackerConfig { res_x: d.res_x, res_y: d.res_y, par: d.par, ..(**c).clone() };
            let text = TrackerSpec { config: c, pyramid: None }.to_string();
            // "SM/AM/translation,opt,..." → "SM/AM;opt;..."
            let (head, rest) = text.split_once(',').unwrap_or((text.as_str(), ""));
            let head = head.strip_suffix("/translation").unwrap_or(head);
            let sub = if rest.is_empty() { head.to_string() } else { format!("{head};{}", rest.replace(',', ";")) };
            o.push(format!("sub={sub}"));
        }
        SubTracker::Patch(_) => {}
    }
    if g.fb != base.fb {
        o.push(match g.fb {
            Some(1.0) => "fb".into(),
            Some(t) => format!("fb={t}"),
            None => "fb=off".into(),
        });
    }
    if g.min_inlier_fraction != base.min_inlier_fraction {
        o.push(format!("min-inliers={}", g.min_inlier_fraction));
    }
    if g.seed != base.seed {
        o.push(format!("seed={}", g.seed));
    }
    if g.radius != base.radius {
        o.push(g.radius.map_or("radius=off".into(), |r| format!("radius={r}")));
    }
    o
}

/// The cascade's own options that differ from `base`'s.
fn cascade_options(c: &CascadeConfig, base: &CascadeConfig) -> Vec<String> {
    let mut o = Vec::new();
    if c.reject != base.reject {
        o.push(match c.reject {
            Some(t) => format!("reject={t}"),
            None => "reject=off".into(),
        });
    }
    if c.feedback != base.feedback {
        o.push(format!("feedback={}", u8::from(c.feedback)));
    }
    if c.reinit != base.reinit {
        let d = Reinit::default();
        match c.reinit {
            None => o.push("reinit=off".into()),
            Some(r) if r == d => o.push("reinit".into()),
            Some(r) => {
                if r.threshold != d.threshold {
                    o.push(format!("reinit={}", r.threshold));
                }
                if r.frames != d.frames {
                    o.push(format!("reinit-frames={}", r.frames));
                }
            }
        }
    }
    o
}

/// `c` as a preset with options, when it is one: the preset's name, then the cascade's
/// options, the grid's and `spi` where `c` differs from it; kept only when it parses back to
/// `c` (a difference the preset's options cannot express gives the long form).
fn as_preset(c: &CascadeConfig) -> Option<String> {
    for (name, p) in [("lmes", CascadeConfig::lmes()), ("rklt", CascadeConfig::rklt())] {
        let ([LayerConfig::Grid(g), LayerConfig::Template(t)], [LayerConfig::Grid(pg), _]) =
            (c.layers.as_slice(), p.layers.as_slice())
        else {
            continue;
        };
        let mut opts = cascade_options(c, &p);
        opts.extend(grid_options(g, pg));
        if t.spi {
            opts.push("spi".into());
        }
        let text = std::iter::once(name.to_string()).chain(opts).collect::<Vec<_>>().join(",");
        if text.parse::<LayerConfig>().ok().is_some_and(|back| matches!(&back, LayerConfig::Cascade(b) if **b == *c)) {
            return Some(text);
        }
    }
    None
}

/// Writes `cfg`; `nested` puts a composite in parentheses (a layer or member of another).
fn write(cfg: &LayerConfig, f: &mut fmt::Formatter<'_>, nested: bool) -> fmt::Result {
    let with_options = |f: &mut fmt::Formatter<'_>, body: &str, opts: Vec<String>| {
        if opts.is_empty() && !nested {
            f.write_str(body)
        } else if opts.is_empty() {
            write!(f, "({body})")
        } else {
            write!(f, "({body}),{}", opts.join(","))
        }
    };
    match cfg {
        LayerConfig::Template(c) => write!(f, "{}", TrackerSpec { config: c.clone(), pyramid: None }),
        LayerConfig::Pyramidal(c, l) => write!(f, "{}", TrackerSpec { config: c.clone(), pyramid: Some(*l) }),
        LayerConfig::Particle(c) => {
            write!(f, "pf/{}/{}", c.am.name(), c.ssm)?;
            particle_options(c).iter().try_for_each(|o| write!(f, ",{o}"))
        }
        LayerConfig::Nearest(c) => {
            write!(f, "nn/{}/{}", c.am.name(), c.ssm)?;
            nearest_options(c).iter().try_for_each(|o| write!(f, ",{o}"))
        }
        LayerConfig::Grid(g) => {
            write!(f, "grid/{}", g.ssm)?;
            grid_options(g, &GridConfig::default()).iter().try_for_each(|o| write!(f, ",{o}"))
        }
        LayerConfig::Cascade(c) => {
            if let Some(p) = as_preset(c) {
                return f.write_str(&p);
            }
            let body: Vec<String> = c.layers.iter().map(|l| Nested(l).to_string()).collect();
            with_options(f, &body.join(" + "), cascade_options(c, &CascadeConfig::new(Vec::new())))
        }
        LayerConfig::Parallel(p) => {
            let body: Vec<String> = p.members.iter().map(|l| Nested(l).to_string()).collect();
            let d = ParallelConfig::new(Vec::new());
            let mut opts = Vec::new();
            if p.combine != d.combine {
                opts.push("combine=median".to_string());
            }
            if let Some(t) = p.max_spread {
                opts.push(format!("max-spread={t}"));
            }
            if p.feedback != d.feedback {
                opts.push(format!("feedback={}", u8::from(p.feedback)));
            }
            with_options(f, &body.join(" | "), opts)
        }
    }
}

/// A layer written as a part of another composite.
struct Nested<'a>(&'a LayerConfig);

impl fmt::Display for Nested<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write(self.0, f, true)
    }
}

impl fmt::Display for LayerConfig {
    /// The canonical form of the grammar (module doc): defaults left out, options in a fixed
    /// order, presets by name, so equal configurations print the same string and it parses
    /// back to the same configuration.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write(self, f, false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ssm::estimate::RobustMethod;
    use crate::ssm::SsmKind;

    #[test]
    fn composite_specs_parse_and_print_canonically() {
        for (text, canonical) in [
            ("lmes", "lmes"),
            ("LMES , spi", "lmes,spi"),
            ("rklt,reject=20,feedback=0", "rklt,reject=20,feedback=0"),
            ("lmes,reinit", "lmes,reinit"),
            ("lmes,reinit-frames=3,reinit=2", "lmes,reinit=2,reinit-frames=3"),
            ("(grid + esm/ssd),reinit=0.5", "(grid/homography + esm/ssd/homography),reinit=0.5"),
            ("lmes,est=ransac", "lmes,est=ransac"),
            ("lmes,grid=8x8,fb", "lmes,grid=8x8,fb"),
            ("grid", "grid/homography"),
            ("grid/affine,est=lmeds,grid=8,patch=21,fb=0.5", "grid/affine,est=lms,grid=8x8,patch=21,fb=0.5"),
            ("grid,sub=esm/ssd;lm;max-iters=10", "grid/homography,sub=esm/ssd;lm;max-iters=10"),
            ("grid,radius=off", "grid/homography,radius=off"),
            ("lmes,radius=30", "lmes,radius=30"),
            ("lmes,share=2", "lmes,share=2"),
            ("grid,levels=3,share=0", "grid/homography,levels=3"),
            ("grid,est=lms + esm/ncc", "lmes,reject=off"),
            ("grid,est=lms + esm/ncc/affine", "grid/homography,est=lms + esm/ncc/affine"),
            ("(grid,est=lms + esm/ncc),reject=15", "lmes"),
            ("(grid + iclk/ssd),reject=10", "rklt,reject=10"),
            ("(grid + fclk/ssd),reject=10", "(grid/homography + fclk/ssd/homography),reject=10"),
            ("iclk/ssd,pyramid=4 + esm/ncc", "iclk/ssd/homography,pyramid=4 + esm/ncc/homography"),
            (
                "(iclk/ssd | fclk/ssd | esm/ssd),combine=median,max-spread=5",
                "(iclk/ssd/homography | fclk/ssd/homography | esm/ssd/homography),combine=median,max-spread=5",
            ),
            ("iclk/ssd | fclk/ssd", "iclk/ssd/homography | fclk/ssd/homography"),
            ("grid + fclk/ssd | esm/ncc", "(grid/homography + fclk/ssd/homography) | esm/ncc/homography"),
            ("(lmes) + iclk/ssd", "lmes + iclk/ssd/homography"),
            ("(grid + (iclk/ssd + esm/ssd))", "grid/homography + (iclk/ssd/homography + esm/ssd/homography)"),
            ("grid,est=ransac + iclk/ssd", "rklt,reject=off"),
            ("pf", "pf/ssd/homography"),
            ("PF/ncc, particles=200,seed=3", "pf/ncc/homography,particles=200,seed=3"),
            ("pf/ssd/sl3,sampler=nsl32,resampling=residual", "pf/ssd/sl3,sampler=nsl32,resampling=residual"),
            ("pf/ssd,sampler=nhom-mix,estimate=mean,ar=0", "pf/ssd/homography,ar=0,estimate=mean"),
            ("pf/ssd+ncc + fclk/ssd", "pf/ssd+ncc/homography + fclk/ssd/homography"),
            ("pf/mi,res=40 + fclk/mi", "pf/mi/homography,res=40 + fclk/mi/homography"),
            ("nn", "nn/ssd/homography"),
            ("NN/zncc,samples=500,seed=4", "nn/zncc/homography,samples=500,seed=4"),
            ("nn,index=kdt,checks=20", "nn/ssd/homography,index=kdt,checks=20"),
            ("nn,checks=20,index=kdt", "nn/ssd/homography,index=kdt,checks=20"),
            ("nn,index=hkmt,branching=16", "nn/ssd/homography,branching=16"),
            ("nn,index=gnn,degree=50,steps=10", "nn/ssd/homography,index=gnn,degree=50"),
            ("nn/mi,sampler=nhom-mix,res=40", "nn/mi/homography,sampler=nhom-mix,res=40"),
            ("nn,index=exact + iclk/ssd", "nn/ssd/homography,index=exact + iclk/ssd/homography"),
            ("pffc", "pf/ssd/homography + fclk/ssd/homography,lm"),
            ("nnic/mi", "nn/mi/homography + iclk/mi/homography,lm"),
            ("nnic,reinit", "(nn/ssd/homography + iclk/ssd/homography,lm),reinit"),
            (
                "nn3",
                "nn/ssd/homography,samples=667 + nn/ssd/homography,samples=667,sampler=nhom2 + nn/ssd/homography,samples=666,sampler=nhom1",
            ),
            (
                "nn3ic/ncc",
                "nn/ncc/homography,samples=667 + nn/ncc/homography,samples=667,sampler=nhom2 + nn/ncc/homography,samples=666,sampler=nhom1 + iclk/ncc/homography,lm",
            ),
            (
                "pf3",
                "pf/ssd/homography,sampler=nhom4 + pf/ssd/homography,sampler=nhom2 + pf/ssd/homography,sampler=nhom1",
            ),
        ] {
            let c: LayerConfig = text.parse().unwrap_or_else(|e| panic!("{text}: {e}"));
            assert_eq!(c.to_string(), canonical, "{text}");
            let back: LayerConfig = canonical.parse().unwrap_or_else(|e| panic!("{canonical}: {e}"));
            assert_eq!(back, c, "{canonical} parses back to another configuration");
        }
        let LayerConfig::Cascade(c) = "lmes,spi,est=ransac,thresh=3".parse().unwrap() else { panic!("a cascade") };
        let (LayerConfig::Grid(g), LayerConfig::Template(t)) = (&c.layers[0], &c.layers[1]) else { panic!() };
        assert_eq!((g.estimator.method, g.estimator.threshold, t.spi), (RobustMethod::Ransac, 3.0, true));
        assert_eq!(c.reject, Some(15.0));
    }

    #[test]
    fn bad_composite_specs_say_why() {
        for (s, needle) in [
            ("lmes,bogus", "unknown option 'bogus'"),
            ("grid,est=foo", "unknown estimator"),
            ("grid,grid=0", "1..=200"),
            ("grid,patch=24", "odd"),
            ("grid,sub=esm/ssd,levels=3", "klt sub-tracker"),
            ("grid,sub=esm", "klt or SM/AM"),
            ("grid + ", "empty layer"),
            ("(grid + iclk/ssd", "without its ')'"),
            ("grid + iclk/ssd)", "without its '('"),
            ("(grid + iclk/ssd),combine=median", "unknown option 'combine'"),
            ("(iclk/ssd),reject=3", "cascade's or a parallel"),
            ("grid + iclk/ssd,spi + esm/ssd,spi", "grid layer right before"),
            ("(grid + iclk/ssd),reject=-1", "positive number"),
            ("grid,est=lms,est=ransac", "given twice"),
            ("grid/foo", "unknown SSM"),
            ("lmes,reject", "needs a value"),
            ("lmes,reinit-frames=0", "in 1..=100"),
            ("lmes,reinit=-1", "positive number"),
            ("pf,bogus=1", "pf: unknown option 'bogus'"),
            ("pf/ssd/affine", "8-DOF SSM"),
            ("pf,particles=0", "at least 1 particle"),
            ("pf,sampler=nhom7", "nhom1 to nhom5"),
            ("pf,estimate=median", "expected max or mean"),
            ("pf/foo", "unknown appearance model"),
            ("pf/ssd/homography/x", "expected pf, pf/AM or pf/AM/SSM"),
            ("nn,bogus=1", "nn: unknown option 'bogus'"),
            ("nn,degree=5", "not a parameter of the hkmt index"),
            ("nn,index=kdt,branching=3", "not a parameter of the kdt index"),
            ("nn,index=flann", "exact, kdt, hkmt or gnn"),
            ("nn,samples=0", "at least 1 sample"),
            ("nn,sampler=nsl31", "not for NN"),
            ("nn/ssd/affine", "8-DOF SSM"),
            ("nn,index=hkmt,branching=1", "branching"),
            ("nn/ssd/homography/x", "expected nn, nn/AM or nn/AM/SSM"),
            ("nnic/foo", "unknown appearance model"),
        ] {
            let e = s.parse::<LayerConfig>().unwrap_err();
            assert!(e.contains(needle), "{s}: {e}");
        }
    }

    #[test]
    fn a_grid_of_patch_trackers_keeps_its_sub_trackers_options() {
        let LayerConfig::Grid(g) = "grid,sub=fclk/ncc;lm".parse().unwrap() else { panic!("a grid") };
        let SubTracker::Patch(c) = &g.sub else { panic!("patch sub-trackers") };
        assert_eq!((c.sm, c.am, c.ssm, c.lm), (crate::SmKind::Fclk, crate::AmKind::Ncc, SsmKind::Translation, true));
    }
}
