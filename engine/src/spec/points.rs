//! The point tracker as a short string, `klt[,OPTION...]`, what the bindings (C ABI, Python)
//! take to make a [`crate::points::PointTracks`]: `klt`, `klt,window=15,levels=3` or
//! `klt,fb=0.5,min-correlation=off`.
//!
//! Options (the fields of [`KltConfig`], same defaults): `window=N` (odd side, 21),
//! `levels=N` (4), `max-iters=N` (30), `epsilon=PX` (0.01), `min-eigen=X` (0.01),
//! `fb=PX|off` (the forward-backward check, off), `min-correlation=C|off` (0.5),
//! `share=N` (the shared coarse levels, 0) and `par=rayon|seq` (threading, rayon).
//!
//! [`KltConfig`]'s `Display` writes the canonical form, only the options that differ from the
//! defaults, which parses back to the same configuration.
use std::fmt;
use std::str::FromStr;

use crate::config::Par;
use crate::points::KltConfig;

impl FromStr for KltConfig {
    type Err = String;
    /// Parses `klt[,OPTION...]` (module doc) and checks the ranges ([`KltConfig::validate`]).
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let mut parts = s.split(',');
        let head = parts.next().unwrap_or_default().trim();
        if !head.eq_ignore_ascii_case("klt") {
            return Err(format!("'{head}': a point tracker is 'klt[,option...]', e.g. klt,window=15"));
        }
        let mut c = KltConfig::default();
        for opt in parts.map(str::trim).filter(|o| !o.is_empty()) {
            let (key, value) = match opt.split_once('=') {
                Some((k, v)) => (k.trim().to_ascii_lowercase().replace('_', "-"), v.trim()),
                None => return Err(format!("option '{opt}' needs a value ({opt}=...)")),
            };
            let off = value.eq_ignore_ascii_case("off");
            match key.as_str() {
                "window" => c.window = num(&key, value)?,
                "levels" => c.levels = num(&key, value)?,
                "max-iters" => c.max_iters = num(&key, value)?,
                "epsilon" => c.epsilon = num(&key, value)?,
                "min-eigen" => c.min_eigen = num(&key, value)?,
                "fb" => c.fb_threshold = if off { None } else { Some(num(&key, value)?) },
                "min-correlation" => c.min_correlation = if off { None } else { Some(num(&key, value)?) },
                "share" => c.shared_levels = num(&key, value)?,
                "par" => {
                    c.par = match value.to_ascii_lowercase().as_str() {
                        "rayon" => Par::Rayon,
                        "seq" => Par::Seq,
                        _ => return Err(format!("option 'par': '{value}' is not rayon or seq")),
                    }
                }
                _ => {
                    return Err(format!(
                        "klt: unknown option '{key}' (expected window, levels, max-iters, epsilon, min-eigen, fb, min-correlation, share, par)"
                    ))
                }
            }
        }
        c.validate().map_err(|e| e.to_string())?;
        Ok(c)
    }
}

/// `value` as a number of type `T`, or a message naming `key`.
fn num<T: FromStr>(key: &str, value: &str) -> std::result::Result<T, String> {
    value.parse().map_err(|_| format!("option '{key}': '{value}' is not a valid number here"))
}

impl fmt::Display for KltConfig {
    /// The canonical short form: `klt` and the options that differ from the defaults.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let d = KltConfig::default();
        f.write_str("klt")?;
        if self.window != d.window {
            write!(f, ",window={}", self.window)?;
        }
        if self.levels != d.levels {
            write!(f, ",levels={}", self.levels)?;
        }
        if self.max_iters != d.max_iters {
            write!(f, ",max-iters={}", self.max_iters)?;
        }
        if self.epsilon != d.epsilon {
            write!(f, ",epsilon={}", self.epsilon)?;
        }
        if self.min_eigen != d.min_eigen {
            write!(f, ",min-eigen={}", self.min_eigen)?;
        }
        if let Some(t) = self.fb_threshold {
            write!(f, ",fb={t}")?;
        }
        match self.min_correlation {
            None => f.write_str(",min-correlation=off")?,
            Some(c) if Some(c) != d.min_correlation => write!(f, ",min-correlation={c}")?,
            Some(_) => {}
        }
        if self.shared_levels != d.shared_levels {
            write!(f, ",share={}", self.shared_levels)?;
        }
        if self.par == Par::Seq {
            f.write_str(",par=seq")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_every_option_and_prints_back() {
        let c: KltConfig =
            "klt, window=15, levels=3, max-iters=20, epsilon=0.05, min-eigen=0.5, fb=0.75, min-correlation=0.6, share=1, par=seq"
                .parse()
                .unwrap();
        let want = KltConfig {
            window: 15,
            levels: 3,
            max_iters: 20,
            epsilon: 0.05,
            min_eigen: 0.5,
            fb_threshold: Some(0.75),
            min_correlation: Some(0.6),
            shared_levels: 1,
            par: Par::Seq,
        };
        assert_eq!(c, want);
        let s = c.to_string();
        assert_eq!(s, "klt,window=15,levels=3,max-iters=20,epsilon=0.05,min-eigen=0.5,fb=0.75,min-correlation=0.6,share=1,par=seq");
        assert_eq!(s.parse::<KltConfig>().unwrap(), c);
        assert_eq!("KLT".parse::<KltConfig>().unwrap(), KltConfig::default());
        assert_eq!(KltConfig::default().to_string(), "klt");
        let off: KltConfig = "klt,min_correlation=off,fb=off".parse().unwrap();
        assert_eq!(off.min_correlation, None);
        assert_eq!(off.to_string().parse::<KltConfig>().unwrap(), off);
    }

    #[test]
    fn rejects_bad_strings_with_the_reason() {
        for (s, why) in [
            ("", "a point tracker is"),
            ("iclk/ssd", "a point tracker is"),
            ("klt,window=20", "must be odd"),
            ("klt,window=x", "'x' is not a valid number"),
            ("klt,levels=0", "levels = 0"),
            ("klt,radius=4", "unknown option 'radius'"),
            ("klt,fb", "needs a value"),
            ("klt,fb=-1", "fb_threshold = -1"),
            ("klt,min-correlation=2", "in [-1, 1]"),
            ("klt,share=4", "less than levels"),
            ("klt,par=gpu", "not rayon or seq"),
        ] {
            let e = s.parse::<KltConfig>().unwrap_err();
            assert!(e.contains(why), "{s:?}: {e}");
        }
    }
}
