//! Tracker specifications: every tracker the engine runs, written as one short string or as a
//! TOML table, shared by `regtrack track --config` and `regtrack eval` (and the bindings).
//!
//! A template tracker is `SM/AM[/SSM][,OPTION...]` ([`TrackerSpec`]), for example
//! `esm/ncc/homography`, `iclk/ssd/affine,lm,res=40` or `fclk/ssd,ilm=gb,hessian=sum`. The SSM
//! defaults to `homography`. Options: the flags `lm`, `rgb`, `second-order` and `spi`
//! (selective pixel integration: after a grid layer, the pixels of its outlier cells are
//! masked), and `hessian=`, `ilm=`, `res=`, `res-x=`, `res-y=`, `max-iters=`, `epsilon=`,
//! `min-valid=`, `pyramid=`, `c1=`, `c2=`, `riu-c=`, `ngf-eta=`, `bins=`, `preseed=`. The AM
//! may be a sum of two, `esm/ssd+ncc` (SumOfAMs); a model constant then reaches every term that
//! reads it.
//!
//! Composites (grids, cascades `A + B`, parallel trackers `A | B`, the presets `lmes` and
//! `rklt`) extend the grammar ([`composite`] has it in full), for example `lmes,spi`,
//! `grid/affine,est=lms + esm/ncc` or `(iclk/ssd | fclk/ssd),combine=median`.
//!
//! The point tracker has a string of its own, `klt[,OPTION...]` (`klt,window=15,fb=0.5`), parsed
//! into a [`crate::points::KltConfig`] (`points.rs` has the options).
//!
//! [`Spec`]'s `Display` writes the canonical form: the names and only the options that differ
//! from the defaults, in a fixed order, so two specs of the same tracker print the same string
//! (the evaluation runner keys its results on it) and it parses back to the same tracker.
//!
//! The TOML form has the template tracker's keys (`_` or `-`), or one `spec` string, one table
//! per tracker:
//!
//! ```toml
//! [[tracker]]
//! sm = "esm"
//! am = "ncc"
//! ssm = "homography"
//! lm = true
//! res = 40
//!
//! [[tracker]]
//! spec = "lmes,spi"
//! ```
//! A file may also hold a single tracker as top-level keys.
pub mod composite;
mod points;
mod tracker;

use std::fmt;
use std::path::Path;
use std::str::FromStr;

#[cfg(feature = "toml")]
pub use tracker::parse_toml;
pub use tracker::{parse_am, TrackerSpec};

use crate::composite::LayerConfig;
use crate::error::{Error, Result};

/// Any tracker: a template tracker (single-level or pyramidal) or a composite.
#[derive(Clone, Debug, PartialEq)]
pub enum Spec {
    /// A template tracker; a pyramid makes it coarse to fine.
    Tracker(TrackerSpec),
    /// A grid, cascade or parallel tracker (a template tracker is always [`Spec::Tracker`]).
    Composite(LayerConfig),
}

impl Spec {
    /// The template tracker, if this is one.
    pub fn tracker(&self) -> Option<&TrackerSpec> {
        match self {
            Spec::Tracker(t) => Some(t),
            Spec::Composite(_) => None,
        }
    }

    /// Checks the tracker ([`TrackerSpec::validate`]; a composite by building its empty batch,
    /// which checks every part).
    pub fn validate(&self) -> Result<()> {
        match self {
            Spec::Tracker(t) => t.validate(),
            Spec::Composite(c) => crate::composite::CompositeBatch::new(c.clone()).map(|_| ()),
        }
    }

    /// Every setting written out, defaults resolved ([`TrackerSpec::settings`] for a template
    /// tracker; a composite's canonical form names all of its parts' settings that are not
    /// defaults, and each template part's full settings follow). Not meant to be parsed back.
    pub fn settings(&self) -> String {
        match self {
            Spec::Tracker(t) => t.settings(),
            Spec::Composite(c) => {
                let mut parts = vec![c.to_string()];
                c.visit_templates(&mut |cfg, pyramid| {
                    parts.push(TrackerSpec { config: cfg.clone(), pyramid }.settings());
                });
                parts.join(" ; ")
            }
        }
    }

    /// Reads `arg` as a TOML file when it names an existing file (or ends in `.toml`), else as
    /// one spec string. Errors name the file and line.
    pub fn parse_arg(arg: &str) -> Result<Vec<Spec>> {
        let path = Path::new(arg);
        if path.is_file() || arg.ends_with(".toml") {
            #[cfg(feature = "toml")]
            {
                let text = crate::io::read_text(path)?;
                return parse_toml(&text).map_err(|(line, msg)| Error::Parse { path: path.into(), line, msg });
            }
            #[cfg(not(feature = "toml"))]
            return Err(Error::Config(format!(
                "tracker '{arg}' is a file: TOML configurations need regtrack-core's `toml` feature"
            )));
        }
        let s: Spec = arg.parse().map_err(|e| Error::Config(format!("tracker '{arg}': {e}")))?;
        Ok(vec![s])
    }
}

impl From<LayerConfig> for Spec {
    /// A template or pyramidal layer becomes [`Spec::Tracker`], anything else a composite.
    fn from(c: LayerConfig) -> Self {
        match c {
            LayerConfig::Template(config) => Spec::Tracker(TrackerSpec { config, pyramid: None }),
            LayerConfig::Pyramidal(config, l) => Spec::Tracker(TrackerSpec { config, pyramid: Some(l) }),
            c => Spec::Composite(c),
        }
    }
}

impl From<TrackerSpec> for Spec {
    fn from(t: TrackerSpec) -> Self {
        Spec::Tracker(t)
    }
}

impl FromStr for Spec {
    type Err = String;
    /// Parses the full grammar (module doc) and checks it.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        Ok(s.parse::<LayerConfig>()?.into())
    }
}

impl fmt::Display for Spec {
    /// The canonical form.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Spec::Tracker(t) => t.fmt(f),
            Spec::Composite(c) => c.fmt(f),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn template_trackers_stay_trackers_and_composites_print_their_parts_settings() {
        let s: Spec = "iclk/ssd,pyramid=3".parse().unwrap();
        assert_eq!(s.tracker().map(|t| t.pyramid), Some(Some(3)));
        let s: Spec = "lmes".parse().unwrap();
        assert!(s.tracker().is_none());
        let settings = s.settings();
        assert!(settings.starts_with("lmes ; esm/ncc/homography,lm=false"), "{settings}");
    }

    #[test]
    #[cfg(feature = "toml")]
    fn toml_tables_hold_composites_or_template_keys() {
        let specs =
            parse_toml("[[tracker]]\nspec = \"lmes,spi\"\n\n[[tracker]]\nsm = \"esm\"\nam = \"ncc\"\n").unwrap();
        assert_eq!(specs[0].to_string(), "lmes,spi");
        assert_eq!(specs[1].to_string(), "esm/ncc/homography");
        let e = parse_toml("[[tracker]]\nspec = \"lmes\"\nsm = \"esm\"\n").unwrap_err();
        assert!(e.1.contains("no other key"), "{e:?}");
        let e = parse_toml("[[tracker]]\n\nspec = \"lmes,bogus\"\n").unwrap_err();
        assert_eq!(e.0, 3, "{e:?}");
    }
}
