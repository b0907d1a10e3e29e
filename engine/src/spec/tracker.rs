//! Template-tracker specifications: a [`TrackerConfig`] (plus an optional pyramid) as the short
//! string `SM/AM[/SSM][,OPTION...]` or a TOML table (the module doc of [`crate::spec`]).
use std::fmt;
use std::str::FromStr;

#[cfg(feature = "toml")]
use super::Spec;
use crate::config::{AmKind, AmParams, AmTermConfig, NgfEta, TrackerConfig};
use crate::error::{Error, Result};

/// A tracker as the command line and the evaluation runner name it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrackerSpec {
    /// The tracker's configuration.
    pub config: TrackerConfig,
    /// Coarse-to-fine levels ([`crate::pyramidal`]); `None` tracks at full resolution only.
    pub pyramid: Option<usize>,
}

impl TrackerSpec {
    /// Sets one option (`key` in the short form's spelling, `_` accepted for `-`); `value` is
    /// `None` for a bare flag.
    pub fn set(&mut self, key: &str, value: Option<&str>) -> std::result::Result<(), String> {
        let key = key.trim().to_ascii_lowercase().replace('_', "-");
        let c = &mut self.config;
        fn need<'v>(key: &str, v: Option<&'v str>) -> std::result::Result<&'v str, String> {
            v.map(str::trim).ok_or_else(|| format!("option '{key}' needs a value ({key}=...)"))
        }
        let flag = |v: Option<&str>| -> std::result::Result<bool, String> {
            match v.map(|s| s.trim().to_ascii_lowercase()) {
                None => Ok(true),
                Some(s) if s == "true" || s == "1" || s == "yes" => Ok(true),
                Some(s) if s == "false" || s == "0" || s == "no" => Ok(false),
                Some(s) => Err(format!("option '{key}': '{s}' is not true or false")),
            }
        };
        fn num<T: FromStr>(key: &str, v: &str) -> std::result::Result<T, String> {
            v.parse().map_err(|_| match v.parse::<f64>() {
                Ok(x) if x < 0.0 => format!("option '{key}': {v} is negative; it must be a positive whole number"),
                Ok(_) => format!("option '{key}': '{v}' is not a whole number"),
                Err(_) => format!("option '{key}': '{v}' is not a valid number"),
            })
        }
        match key.as_str() {
            "sm" => c.sm = need(&key, value)?.parse()?,
            "am" => {
                (c.am, c.am_terms) = parse_am(need(&key, value)?)?;
                c.am_params = None;
            }
            "ssm" => c.ssm = need(&key, value)?.parse()?,
            "lm" => c.lm = flag(value)?,
            "rgb" => c.rgb = flag(value)?,
            "second-order" => c.second_order = flag(value)?,
            "spi" => c.spi = flag(value)?,
            "spi-residual" => {
                c.spi_residual = match value.map(str::trim) {
                    None => Some(3.0),
                    Some(v) if v.eq_ignore_ascii_case("off") => None,
                    Some(v) => Some(num(&key, v)?),
                }
            }
            "hessian" => c.hessian = Some(need(&key, value)?.parse()?),
            "ilm" => {
                let v = need(&key, value)?;
                c.ilm = if v.eq_ignore_ascii_case("none") { None } else { Some(v.parse()?) };
            }
            "res" => {
                let r = num(&key, need(&key, value)?)?;
                (c.res_x, c.res_y) = (r, r);
            }
            "res-x" => c.res_x = num(&key, need(&key, value)?)?,
            "res-y" => c.res_y = num(&key, need(&key, value)?)?,
            "max-iters" => c.max_iters = num(&key, need(&key, value)?)?,
            "epsilon" => c.epsilon = num(&key, need(&key, value)?)?,
            "min-valid" | "min-valid-fraction" => c.min_valid_fraction = num(&key, need(&key, value)?)?,
            "pyramid" => {
                let l: usize = num(&key, need(&key, value)?)?;
                if l == 0 {
                    return Err("option 'pyramid': needs at least 1 level".into());
                }
                self.pyramid = (l > 1).then_some(l);
            }
            "ngf-eta" => {
                let eta: NgfEta = need(&key, value)?.parse()?;
                c.set_am_constant(&key, |p| p.ngf_eta = eta)?;
            }
            "c1" | "c2" | "riu-c" | "preseed" => {
                let v: f64 = num(&key, need(&key, value)?)?;
                c.set_am_constant(&key, |p| match key.as_str() {
                    "c1" => p.c1 = v,
                    "c2" => p.c2 = v,
                    "riu-c" => p.riu_c = v,
                    _ => p.preseed = v,
                })?;
            }
            "bins" => {
                let bins: usize = num(&key, need(&key, value)?)?;
                c.set_am_constant(&key, |p| p.bins = bins)?;
            }
            _ => {
                return Err(format!(
                    "unknown option '{key}' (expected lm, rgb, second-order, spi, spi-residual, hessian, ilm, res, res-x, res-y, max-iters, epsilon, min-valid, pyramid, c1, c2, riu-c, ngf-eta, bins, preseed)"
                ))
            }
        }
        Ok(())
    }

    /// Builds a spec from `(key, value)` options in any order (`sm` and `am` are set first: the
    /// model constants depend on the model) and validates it. The rules every form shares (the
    /// short string, TOML, the command line): a key may be given once; `res` sets both axes,
    /// so it cannot be combined with `res-x` or `res-y`; a constant the model does not read is
    /// an error. An error is `(index of the offending option, message)`.
    pub fn from_options(options: &[(&str, Option<&str>)]) -> std::result::Result<TrackerSpec, (usize, String)> {
        let canon = |k: &str| {
            let k = k.trim().to_ascii_lowercase().replace('_', "-");
            if k == "min-valid-fraction" {
                "min-valid".to_string()
            } else {
                k
            }
        };
        let keys: Vec<String> = options.iter().map(|(k, _)| canon(k)).collect();
        for (i, k) in keys.iter().enumerate() {
            if keys[..i].contains(k) {
                return Err((i, format!("option '{k}' is given twice")));
            }
        }
        if let (Some(r), Some(x)) =
            (keys.iter().position(|k| k == "res"), keys.iter().position(|k| k == "res-x" || k == "res-y"))
        {
            return Err((
                r.max(x),
                format!("give res (both axes) or res-x / res-y, not both ('res' and '{}')", keys[x]),
            ));
        }
        for name in ["sm", "am"] {
            if !keys.iter().any(|k| k == name) {
                return Err((0, "a tracker needs at least 'sm' and 'am'".into()));
            }
        }
        let mut order: Vec<usize> = (0..options.len()).collect();
        order.sort_by_key(|&i| !matches!(keys[i].as_str(), "sm" | "am"));
        let mut spec = TrackerSpec::default();
        for i in order {
            spec.set(&keys[i], options[i].1).map_err(|e| (i, e))?;
        }
        spec.normalize();
        spec.validate().map_err(|e| {
            let msg = match e {
                Error::Config(m) => m,
                e => e.to_string(),
            };
            (options.len(), msg)
        })?;
        Ok(spec)
    }

    /// Drops settings equal to their defaults that are stored as overrides (the method's own
    /// Hessian, the model's own constants), so that equal trackers compare equal.
    pub fn normalize(&mut self) {
        let c = &mut self.config;
        if c.hessian == Some(c.sm.default_hessian()) {
            c.hessian = None;
        }
        c.normalize_am();
    }

    /// Checks the configuration ([`TrackerConfig::validate`]) and the pyramid (gray only).
    pub fn validate(&self) -> Result<()> {
        self.config.validate()?;
        if self.pyramid.is_some() && self.config.rgb {
            return Err(Error::Config("a pyramid tracks gray frames; drop rgb".into()));
        }
        if self.config.res_x < 2 || self.config.res_y < 2 {
            return Err(Error::Config(format!(
                "the sampling grid {}x{} needs at least 2 points per axis",
                self.config.res_x, self.config.res_y
            )));
        }
        Ok(())
    }
}

/// The appearance model of a spec, `AM` or a sum `AM+AM` (SumOfAMs): its kind and, for a
/// sum, its terms with their default constants (the configuration checks the terms further).
pub fn parse_am(v: &str) -> std::result::Result<(AmKind, Option<[AmTermConfig; 2]>), String> {
    let names: Vec<&str> = v.split('+').map(str::trim).collect();
    match names.as_slice() {
        [one] => Ok((one.parse()?, None)),
        [a, b] => {
            let term = |n: &str| n.parse().map(|am| AmTermConfig { am, am_params: None });
            Ok((AmKind::Sum, Some([term(a)?, term(b)?])))
        }
        _ => Err(format!("'{v}': a sum of appearance models has two terms (e.g. ssd+ncc)")),
    }
}

impl FromStr for TrackerSpec {
    type Err = String;
    /// Parses the short form (see the module doc) and validates it.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let mut parts = s.split(',');
        let head = parts.next().unwrap_or_default().trim();
        let names: Vec<&str> = head.split('/').map(str::trim).collect();
        if !(2..=3).contains(&names.len()) || names.iter().any(|n| n.is_empty()) {
            return Err(format!("'{head}': expected SM/AM or SM/AM/SSM, e.g. esm/ncc/homography"));
        }
        let mut options: Vec<(&str, Option<&str>)> = vec![("sm", Some(names[0])), ("am", Some(names[1]))];
        if let Some(ssm) = names.get(2) {
            options.push(("ssm", Some(ssm)));
        }
        for opt in parts {
            let opt = opt.trim();
            if opt.is_empty() {
                continue;
            }
            if matches!(opt.split('=').next().map(str::trim), Some("sm" | "am" | "ssm")) {
                return Err(format!("'{opt}': the SM, AM and SSM go in the SM/AM/SSM head"));
            }
            match opt.split_once('=') {
                Some((k, v)) => options.push((k, Some(v))),
                None => options.push((opt, None)),
            }
        }
        TrackerSpec::from_options(&options).map_err(|(_, e)| e)
    }
}

impl TrackerSpec {
    /// Every setting written out, the defaults resolved (the Hessian the search method takes,
    /// the appearance model's constants): what the tracker runs with in this version. The
    /// short form ([`fmt::Display`]) leaves defaults out, so it names the same tracker across
    /// versions even when a default changes (ESM's Hessian did); a results folder records both
    /// and resumes only with the same settings. Not meant to be parsed back.
    pub fn settings(&self) -> String {
        let c = &self.config;
        let opt = |v: Option<String>| v.unwrap_or_else(|| "none".into());
        let constants = |p: &AmParams| {
            format!(
                "c1={},c2={},riu-c={},ngf-eta={},bins={},preseed={}",
                p.c1, p.c2, p.riu_c, p.ngf_eta, p.bins, p.preseed
            )
        };
        // (A sum's constants per term: `mi[c1=...,preseed=...]+ncc[...]`.)
        let parts = c.am_parts();
        let constants = match parts.as_slice() {
            [(_, p)] => constants(p),
            parts => parts.iter().map(|(k, p)| format!("{k}[{}]", constants(p))).collect::<Vec<_>>().join("+"),
        };
        format!(
            "{}/{}/{},lm={},rgb={},hessian={},second-order={},ilm={},res-x={},res-y={},max-iters={},epsilon={},\
             min-valid={},pyramid={},{constants}",
            c.sm,
            c.am_name(),
            c.ssm,
            c.lm,
            c.rgb,
            c.hessian_kind(),
            c.second_order,
            opt(c.ilm.map(|i| i.to_string())),
            c.res_x,
            c.res_y,
            c.max_iters,
            c.epsilon,
            c.min_valid_fraction,
            opt(self.pyramid.map(|l| l.to_string())),
        ) + if c.spi { ",spi" } else { "" }
            + &c.spi_residual.map(|k| format!(",spi-residual={k}")).unwrap_or_default()
    }
}

impl fmt::Display for TrackerSpec {
    /// The canonical short form.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let c = &self.config;
        let d = TrackerConfig::default();
        write!(f, "{}/{}/{}", c.sm, c.am_name(), c.ssm)?;
        if c.lm {
            f.write_str(",lm")?;
        }
        if c.rgb {
            f.write_str(",rgb")?;
        }
        if let Some(h) = c.hessian.filter(|&h| h != c.sm.default_hessian()) {
            write!(f, ",hessian={h}")?;
        }
        if c.second_order {
            f.write_str(",second-order")?;
        }
        if c.spi {
            f.write_str(",spi")?;
        }
        if let Some(k) = c.spi_residual {
            write!(f, ",spi-residual={k}")?;
        }
        if let Some(i) = c.ilm {
            write!(f, ",ilm={i}")?;
        }
        match (c.res_x, c.res_y) {
            (x, y) if x == y && x != d.res_x => write!(f, ",res={x}")?,
            (x, y) if x != y => write!(f, ",res-x={x},res-y={y}")?,
            _ => {}
        }
        if c.max_iters != d.max_iters {
            write!(f, ",max-iters={}", c.max_iters)?;
        }
        if c.epsilon != d.epsilon {
            write!(f, ",epsilon={}", c.epsilon)?;
        }
        if c.min_valid_fraction != d.min_valid_fraction {
            write!(f, ",min-valid={}", c.min_valid_fraction)?;
        }
        if let Some(l) = self.pyramid {
            write!(f, ",pyramid={l}")?;
        }
        for (name, v) in c.am_changed() {
            write!(f, ",{name}={v}")?;
        }
        Ok(())
    }
}

/// Parses a TOML tracker file: `[[tracker]]` tables, or one tracker as top-level keys; a table
/// is either a template tracker's keys or one `spec = "..."` string of the full grammar (a
/// composite). An error is `(1-based line, message)`. (With the `toml` feature.)
#[cfg(feature = "toml")]
pub fn parse_toml(text: &str) -> std::result::Result<Vec<Spec>, (usize, String)> {
    // A UTF-8 byte-order mark (Windows editors write one) is not part of the TOML.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let line_of = |offset: usize| text[..offset.min(text.len())].matches('\n').count() + 1;
    let doc: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| (e.span().map_or(1, |s| line_of(s.start)), e.message().to_string()))?;
    // Lines of the tables, to point errors at the tracker they concern.
    let table_lines: Vec<usize> =
        text.lines().enumerate().filter(|(_, l)| l.trim() == "[[tracker]]").map(|(i, _)| i + 1).collect();
    let tables: Vec<(usize, &toml::Table)> = match doc.get("tracker") {
        Some(toml::Value::Array(a)) => a
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let line = table_lines.get(i).copied().unwrap_or(1);
                v.as_table().map(|t| (line, t)).ok_or((line, "each [[tracker]] must be a table".to_string()))
            })
            .collect::<std::result::Result<_, _>>()?,
        Some(_) => return Err((1, "'tracker' must be an array of tables ([[tracker]])".into())),
        None => vec![(1, &doc)],
    };
    if tables.is_empty() {
        return Err((1, "no tracker in the file".into()));
    }
    let mut specs = Vec::with_capacity(tables.len());
    for (line, t) in tables {
        let key_line = |k: &str| {
            text.lines()
                .enumerate()
                .skip(line.saturating_sub(1))
                .find(|(_, l)| l.trim_start().strip_prefix(k).is_some_and(|r| r.trim_start().starts_with('=')))
                .map_or(line, |(i, _)| i + 1)
        };
        if let Some(v) = t.get("spec") {
            let line = key_line("spec");
            if t.len() > 1 {
                return Err((
                    line,
                    "a table with 'spec' holds no other key (the options go in the spec string)".into(),
                ));
            }
            let text = v.as_str().ok_or((line, "'spec' must be a string".to_string()))?;
            specs.push(text.parse().map_err(|e| (line, format!("spec '{text}': {e}")))?);
            continue;
        }
        let mut values: Vec<(&str, String)> = Vec::with_capacity(t.len());
        for (k, v) in t {
            let value = match v {
                toml::Value::String(s) => s.clone(),
                toml::Value::Integer(i) => i.to_string(),
                toml::Value::Float(x) => x.to_string(),
                toml::Value::Boolean(b) => b.to_string(),
                _ => return Err((key_line(k), format!("'{k}': expected a string, number or boolean"))),
            };
            values.push((k.as_str(), value));
        }
        let options: Vec<(&str, Option<&str>)> = values.iter().map(|(k, v)| (*k, Some(v.as_str()))).collect();
        let spec = TrackerSpec::from_options(&options)
            .map_err(|(i, e)| (options.get(i).map_or(line, |(k, _)| key_line(k)), e))?;
        specs.push(Spec::Tracker(spec));
    }
    Ok(specs)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{AmKind, SmKind};
    use crate::ssm::SsmKind;

    #[test]
    fn short_strings_parse_and_print_canonically() {
        let s: TrackerSpec = "ESM/ncc".parse().unwrap();
        assert_eq!((s.config.sm, s.config.am, s.config.ssm), (SmKind::Esm, AmKind::Ncc, SsmKind::Homography));
        assert_eq!(s.to_string(), "esm/ncc/homography");
        let s: TrackerSpec = "iclk/ssd/affine, res=40 ,lm,hessian=initial,pyramid=3,epsilon=0.001".parse().unwrap();
        assert_eq!(s.to_string(), "iclk/ssd/affine,lm,res=40,epsilon=0.001,pyramid=3");
        assert_eq!(s.to_string().parse::<TrackerSpec>().unwrap(), s);
        let s: TrackerSpec = "fclk/ssd,ilm=gb,hessian=sum".parse().unwrap();
        assert_eq!(s.to_string(), "fclk/ssd/homography,hessian=sum,ilm=gb");
        let s: TrackerSpec = "esm/ncc,spi-residual,spi".parse().unwrap();
        assert_eq!(s.to_string(), "esm/ncc/homography,spi,spi-residual=3");
        assert_eq!(s.to_string().parse::<TrackerSpec>().unwrap(), s);
        let s: TrackerSpec = "iclk/ngf,lm,ngf-eta=10".parse().unwrap();
        assert_eq!(s.to_string(), "iclk/ngf/homography,lm,ngf-eta=10");
        assert_eq!(s.config.appearance_model().params.ngf_eta, crate::am::NgfEta::Fixed(10.0));
        let s: TrackerSpec = "esm/scv,lm,bins=32".parse().unwrap();
        assert_eq!(s.to_string(), "esm/scv/homography,lm,bins=32");
        assert_eq!(s.config.appearance_model().params.bins, 32);
        assert_eq!(s.to_string().parse::<TrackerSpec>().unwrap(), s);
        assert!(s.settings().contains(",bins=32"));
        let s: TrackerSpec = "iclk/lscv,bins=64".parse().unwrap();
        assert_eq!(s.to_string(), "iclk/lscv/homography");
        let s: TrackerSpec = "fclk/mi,bins=24,preseed=2.5".parse().unwrap();
        assert_eq!(s.to_string(), "fclk/mi/homography,preseed=2.5,bins=24");
        assert_eq!(s.to_string().parse::<TrackerSpec>().unwrap(), s);
        assert_eq!("iclk/mi,bins=10".parse::<TrackerSpec>().unwrap().to_string(), "iclk/mi/homography");
        // CCRE's bins are Table 8.5's for the method: 12 for ICLK, 16 for the others.
        let bins = |t: &str| t.parse::<TrackerSpec>().unwrap().config.appearance_model().params.bins;
        assert_eq!(
            (bins("iclk/ccre"), bins("fclk/ccre"), bins("esm/ccre"), bins("iclk/ccre,preseed=1")),
            (12, 16, 16, 12)
        );
        assert_eq!("iclk/ccre,bins=12".parse::<TrackerSpec>().unwrap().to_string(), "iclk/ccre/homography");
        assert_eq!("fclk/ccre,bins=12".parse::<TrackerSpec>().unwrap().to_string(), "fclk/ccre/homography,bins=12");
        // NGF's η: the default is the template-relative 1x; the thesis's 100 is written out.
        assert_eq!("iclk/ngf,lm,ngf-eta=1x".parse::<TrackerSpec>().unwrap().to_string(), "iclk/ngf/homography,lm");
        let s: TrackerSpec = "iclk/ngf,lm,ngf-eta=100".parse().unwrap();
        assert_eq!(s.to_string(), "iclk/ngf/homography,lm,ngf-eta=100");
        assert_eq!(s.to_string().parse::<TrackerSpec>().unwrap(), s);
        let s: TrackerSpec = "esm/ngf,lm,ngf-eta=0.5x".parse().unwrap();
        assert_eq!(s.config.appearance_model().params.ngf_eta, crate::am::NgfEta::Template(0.5));
        assert_eq!(s.to_string().parse::<TrackerSpec>().unwrap(), s);
        let s: TrackerSpec = "iclk/ccre,preseed=1".parse().unwrap();
        assert_eq!(s.to_string(), "iclk/ccre/homography,preseed=1");
        assert_eq!(s.to_string().parse::<TrackerSpec>().unwrap(), s);
    }

    /// Sums of models (SumOfAMs): `AM+AM` in the head, options applied to every term that
    /// reads them, printed back canonically; the composite grammar keeps `+` for cascades.
    #[test]
    fn sums_of_models_parse_print_and_share_their_options() {
        let s: TrackerSpec = "esm/SSD + ncc".parse().unwrap();
        assert_eq!((s.config.am, s.config.am_name()), (AmKind::Sum, "ssd+ncc".to_string()));
        assert_eq!(s.to_string(), "esm/ssd+ncc/homography");
        assert_eq!(s.to_string().parse::<TrackerSpec>().unwrap(), s);
        let am = s.config.appearance_model();
        assert_eq!(
            am.parts().map(|a| (a.kind, a.params.grid)).collect::<Vec<_>>(),
            vec![(AmKind::Ssd, (50, 50)), (AmKind::Ncc, (50, 50))]
        );
        // bins reaches both histogram terms (each otherwise keeps its own default: MI 10,
        // CCRE 16 with FCLK), and none of ssd's.
        let bins = |t: &str| -> Vec<usize> {
            let s: TrackerSpec = t.parse().unwrap();
            s.config.appearance_model().parts().map(|a| a.params.bins).collect()
        };
        assert_eq!(bins("fclk/mi+ccre"), vec![10, 16]);
        assert_eq!(bins("fclk/mi+ccre,bins=12"), vec![12, 12]);
        assert_eq!(bins("iclk/ssd+mi,bins=20"), vec![64, 20]);
        let s: TrackerSpec = "fclk/mi+ccre,bins=12,preseed=2".parse().unwrap();
        assert_eq!(s.to_string(), "fclk/mi+ccre/homography,preseed=2,bins=12");
        assert_eq!(s.to_string().parse::<TrackerSpec>().unwrap(), s);
        assert!(s.settings().contains("mi[c1="), "{}", s.settings());
        // A term's default given explicitly is dropped, as for a single model.
        assert_eq!("iclk/ssd+mi,bins=10".parse::<TrackerSpec>().unwrap().to_string(), "iclk/ssd+mi/homography");
        // The library form.
        let c = TrackerConfig::default().with_sum(AmKind::Zncc, AmKind::Mi);
        assert_eq!(TrackerSpec { config: c, pyramid: None }.to_string(), "iclk/zncc+mi/homography");
        // In the composite grammar a `+` before an AM name continues the sum.
        let c: crate::composite::LayerConfig = "esm/ssd+ncc + iclk/ssd".parse().unwrap();
        assert_eq!(c.to_string(), "esm/ssd+ncc/homography + iclk/ssd/homography");
        let c: crate::composite::LayerConfig = "iclk/ssd + esm/ssd+zncc,lm".parse().unwrap();
        assert_eq!(c.to_string(), "iclk/ssd/homography + esm/ssd+zncc/homography,lm");
        #[cfg(feature = "toml")]
        {
            let t = parse_toml("sm = \"fclk\"\nam = \"ncc+mi\"\nbins = 8\n").unwrap();
            assert_eq!(t[0].to_string(), "fclk/ncc+mi/homography,bins=8");
        }
        for (s, needle) in [
            ("iclk/ssd+ncc+mi", "two terms"),
            ("iclk/ssd+foo", "unknown appearance model 'foo'"),
            ("iclk/ngf+ssd,lm", "a sum of models takes ssd, zncc, ncc, ssim, mi, ccre, kld, lkld (ngf is not one"),
            ("iclk/ssd+scv", "(scv is not one"),
            (
                "iclk/ssd+ncc,bins=12",
                "bins is a constant of scv and rscv and lscv and mi and ccre and kld and lkld; ssd+ncc does not use it",
            ),
            ("iclk/ssd+ncc,ilm=gb", "combines with ssd only (thesis §5.3, §9.2.3), not with ssd+ncc"),
            ("iclk/ssd+lkld,res=30", "lkld's 8x8 windows 6 points apart do not fit a 30x30 sampling grid"),
        ] {
            let e = s.parse::<TrackerSpec>().unwrap_err();
            assert!(e.contains(needle), "{s}: {e}");
        }
        // Terms that read the same constant agree on it (the library could set them apart).
        let mut c = TrackerConfig::default().with_sum(AmKind::Mi, AmKind::Ccre);
        let mut p = crate::config::default_am_params(AmKind::Mi, c.sm);
        p.bins = 14;
        c.am_terms.as_mut().unwrap()[0].am_params = Some(p);
        let e = c.validate().unwrap_err().to_string();
        assert!(
            e.contains("an option applies to every term that reads it, but mi has bins = 14 and ccre bins = 12"),
            "{e}"
        );
        let e = TrackerConfig { am: AmKind::Sum, ..Default::default() }.validate().unwrap_err().to_string();
        assert!(e.contains("needs its two terms"), "{e}");
    }

    #[test]
    fn bad_short_strings_say_why() {
        for (s, needle) in [
            ("esm", "expected SM/AM"),
            ("lk/ssd", "unknown search method"),
            ("esm/ssd/foo", "unknown SSM"),
            ("esm/ssd,res=abc", "not a valid number"),
            ("esm/ssd,bogus", "unknown option"),
            ("esm/ssd,res", "needs a value"),
            ("iclk/ssd,ilm=gb,rgb", "gray tracking only"),
            ("esm/ssd,res=1", "at least 2"),
            ("esm/ssd,res=40,res-x=30", "not both"),
            ("esm/ssd,res-y=40,res=30", "not both"),
            ("esm/ssd,lm,lm", "given twice"),
            ("esm/ssd,c1=3", "c1 is a constant of ssim and spss; ssd does not use it"),
            ("esm/ncc,ngf-eta=10", "ngf-eta is a constant of ngf; ncc does not use it"),
            ("esm/ssd,res=-3", "negative"),
            ("esm/ssd,max-iters=2.5", "not a whole number"),
            ("esm/ssd,am=ncc", "SM/AM/SSM head"),
            ("esm/ssd,spi-residual=0", "positive number of deviations"),
            ("iclk/ngf,lm,spi-residual", "ngf differentiates along"),
            (
                "iclk/ssd,bins=32",
                "bins is a constant of scv and rscv and lscv and mi and ccre and kld and lkld; ssd does not use it",
            ),
            ("iclk/scv,bins=1", "2 to 256 histogram bins"),
            ("iclk/rscv,bins=300", "2 to 256 histogram bins"),
            ("iclk/lscv,res=20", "do not fit a 20x20 sampling grid"),
            ("fclk/lkld,res=20", "lkld's 8x8 windows 6 points apart do not fit a 20x20 sampling grid"),
            ("iclk/mi,bins=3", "4 to 256 histogram bins"),
            ("iclk/mi,preseed=-1", "must be a count >= 0"),
            ("iclk/scv,preseed=1", "preseed is a constant of mi and ccre and kld and lkld; scv does not use it"),
            ("iclk/ngf,lm,ngf-eta=-1", "needs ngf-eta > 0"),
            ("iclk/ngf,lm,ngf-eta=1y", "a multiple of the template's mean gradient"),
            ("iclk/ssd,ngf-eta=1x", "ngf-eta is a constant of ngf; ssd does not use it"),
        ] {
            let e = s.parse::<TrackerSpec>().unwrap_err();
            assert!(e.contains(needle), "{s}: {e}");
        }
    }

    #[test]
    #[cfg(feature = "toml")]
    fn toml_files_give_the_same_specs_and_line_numbered_errors() {
        let text = "# two trackers\n[[tracker]]\nsm = \"esm\"\nam = \"ncc\"\n\n[[tracker]]\nsm = \"iclk\"\nam = \"ssd\"\nssm = \"affine\"\nlm = true\nres = 40\n";
        let specs = parse_toml(text).unwrap();
        assert_eq!(specs.len(), 2);
        assert_eq!(specs[0], "esm/ncc".parse().unwrap());
        assert_eq!(specs[1], "iclk/ssd/affine,lm,res=40".parse().unwrap());
        let single = parse_toml("sm = \"fclk\"\nam = \"zncc\"\n").unwrap();
        assert_eq!(single[0].to_string(), "fclk/zncc/homography");
        let e = parse_toml("[[tracker]]\nsm = \"esm\"\nam = \"ncc\"\nres = \"x\"\n").unwrap_err();
        assert_eq!(e.0, 4, "{e:?}");
        // The line is the key's own, not that of a longer key it begins.
        let e = parse_toml("[[tracker]]\nsm = \"esm\"\nam = \"ncc\"\nepsilon_x = 1\nepsilon = \"x\"\n").unwrap_err();
        assert_eq!(e.0, 5, "{e:?}");
        // One rule in every form: res or res-x / res-y.
        let e = parse_toml("[[tracker]]\nsm = \"esm\"\nam = \"ncc\"\nres = 40\nres_x = 30\n").unwrap_err();
        assert!(e.1.contains("not both"), "{e:?}");
        assert_eq!(e.0, 5, "{e:?}");
        let e = parse_toml("\u{feff}sm = \"esm\"\nam = \"ssd\"\nc1 = 3\n").unwrap_err();
        assert!(e.1.contains("c1 is a constant of ssim and spss; ssd does not use it"), "{e:?}");
        let e = parse_toml("[[tracker]]\nsm = \"esm\"\n").unwrap_err();
        assert!(e.1.contains("'sm' and 'am'"), "{e:?}");
        let e = parse_toml("[[tracker]]\nsm = esm\n").unwrap_err();
        assert_eq!(e.0, 2, "{e:?}");
    }
}
