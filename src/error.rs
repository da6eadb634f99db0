//! One error type for the core. Every variant that comes from user input carries the
//! location of the bad field as data, a [`Loc`]: the keys and list indices from the top of
//! the input to the field, in the spirit of pydantic-core's `ErrorDetails.loc`. It shows in
//! the dotted/indexed form users see in their config (`joints[3].link.inertia`); Python gets
//! it as a tuple, `("joints", 3, "link", "inertia")`, on `fbswarm.FbswarmError.loc`.
use std::fmt;

use thiserror::Error;

/// One step of a location: a field of a table or an index into a list.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Key {
    Field(String),
    Index(usize),
}

/// Where a bad value sits: the keys and indices from the top of the input down to it.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Loc(pub Vec<Key>);

impl Loc {
    /// Parses the dotted/indexed form `joints[3].link.inertia` (as `serde_path_to_error`
    /// prints paths and the core names fields); an all-digit segment (`joints.3.mass`) is an
    /// index too. This is the one place a location is read from text.
    pub fn parse(text: &str) -> Loc {
        let mut keys = Vec::new();
        for segment in text.split('.').filter(|s| !s.is_empty()) {
            let (name, mut rest) = match segment.find('[') {
                Some(i) => segment.split_at(i),
                None => (segment, ""),
            };
            if !name.is_empty() {
                keys.push(match name.parse::<usize>() {
                    Ok(i) if name.bytes().all(|b| b.is_ascii_digit()) => Key::Index(i),
                    _ => Key::Field(name.to_string()),
                });
            }
            // `[i]` suffixes; anything that is not one is kept as a field name.
            while let Some(inner) = rest.strip_prefix('[') {
                match inner.find(']') {
                    Some(end) => {
                        let idx = &inner[..end];
                        keys.push(match idx.parse::<usize>() {
                            Ok(i) => Key::Index(i),
                            Err(_) => Key::Field(idx.to_string()),
                        });
                        rest = &inner[end + 1..];
                    }
                    None => {
                        keys.push(Key::Field(rest.to_string()));
                        rest = "";
                    }
                }
            }
            if !rest.is_empty() {
                keys.push(Key::Field(rest.to_string()));
            }
        }
        Loc(keys)
    }

    /// This location inside `outer` (`weights.velocity` inside `scenario`).
    pub fn within(mut self, outer: impl Into<Loc>) -> Loc {
        let mut keys = outer.into().0;
        keys.append(&mut self.0);
        Loc(keys)
    }

    pub fn keys(&self) -> &[Key] {
        &self.0
    }
}

impl fmt::Display for Loc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, key) in self.0.iter().enumerate() {
            match key {
                Key::Field(name) if i == 0 => write!(f, "{name}")?,
                Key::Field(name) => write!(f, ".{name}")?,
                Key::Index(idx) => write!(f, "[{idx}]")?,
            }
        }
        Ok(())
    }
}

impl From<&str> for Loc {
    fn from(text: &str) -> Loc {
        Loc::parse(text)
    }
}

impl From<String> for Loc {
    fn from(text: String) -> Loc {
        Loc::parse(&text)
    }
}

impl From<&String> for Loc {
    fn from(text: &String) -> Loc {
        Loc::parse(text)
    }
}

impl From<Vec<Key>> for Loc {
    fn from(keys: Vec<Key>) -> Loc {
        Loc(keys)
    }
}

fn in_file(file: &Option<String>) -> String {
    file.as_ref().map(|f| format!("{f}: ")).unwrap_or_default()
}

#[derive(Debug, Error, Clone, PartialEq)]
pub enum Error {
    /// A user-supplied value is invalid; `loc` locates it, `file` is the file it came from.
    #[error("{}{loc}: {message}", in_file(file))]
    Invalid {
        loc: Loc,
        message: String,
        file: Option<String>,
    },
    /// A file could not be read or written.
    #[error("{path}: {message}")]
    Io { path: String, message: String },
}

impl Error {
    /// A bad value at `loc` (a [`Loc`], or its dotted text: `"joints[3].link.inertia"`).
    pub fn invalid(loc: impl Into<Loc>, message: impl Into<String>) -> Self {
        Error::Invalid {
            loc: loc.into(),
            message: message.into(),
            file: None,
        }
    }

    /// The same error for a value that sits inside `outer`.
    pub fn within(self, outer: impl Into<Loc>) -> Self {
        match self {
            Error::Invalid { loc, message, file } => Error::Invalid {
                loc: loc.within(outer),
                message,
                file,
            },
            other => other,
        }
    }

    /// The same error, read from `path`.
    pub fn in_file(self, path: &str) -> Self {
        match self {
            Error::Invalid { loc, message, .. } => Error::Invalid {
                loc,
                message,
                file: Some(path.to_string()),
            },
            other => other,
        }
    }

    /// An I/O error on `path`.
    pub fn io(path: impl fmt::Display, err: impl fmt::Display) -> Self {
        Error::Io {
            path: path.to_string(),
            message: err.to_string(),
        }
    }
}

pub type Result<T> = std::result::Result<T, Error>;

/// `v` rounded to `digits` significant digits, as short as it prints (`2.094`, `-120`,
/// `1.5e-7`): numbers in messages, not `2.0943951023931953`.
pub fn round(v: f64, digits: usize) -> String {
    let r = rounded(v, digits);
    if r == 0.0 || !r.is_finite() || (1e-4..1e7).contains(&r.abs()) {
        format!("{r}")
    } else {
        format!("{r:e}")
    }
}

fn rounded(v: f64, digits: usize) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    format!("{:.*e}", digits.clamp(1, 17) - 1, v)
        .parse()
        .unwrap_or(v)
}

/// `v` rounded to the digits that keep it on its side of each of `bounds` (4 at least).
pub fn round_apart(v: f64, bounds: &[f64]) -> String {
    round(v, digits_apart(v, bounds))
}

/// `a` and `b` rounded alike, to the digits that keep them apart (`[0.3, 0.3001]`).
pub fn round_both(a: f64, b: f64) -> (String, String) {
    let k = digits_apart(a, &[b]);
    (round(a, k), round(b, k))
}

/// The significant digits (4 at least) at which `v` still prints on its own side of each of
/// `bounds`: `2.0944 rad is outside [-2.094, 2.094]`, not `2.094 … [-2.094, 2.094]`.
pub fn digits_apart(v: f64, bounds: &[f64]) -> usize {
    (4..=17)
        .find(|&d| {
            let r = rounded(v, d);
            bounds.iter().all(|&b| {
                let rb = rounded(b, d);
                (v < b) == (r < rb) && (v > b) == (r > rb)
            })
        })
        .unwrap_or(17)
}

/// Writes `data` to `path` through a temporary file in the same folder, renamed into place;
/// the temporary file is removed when writing or renaming fails.
pub fn write_atomic(path: &std::path::Path, data: &[u8]) -> Result<()> {
    let io = |e: std::io::Error| Error::io(path.display(), e);
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(format!(".tmp{}", std::process::id()));
    let tmp = std::path::PathBuf::from(tmp);
    let written = std::fs::write(&tmp, data).and_then(|()| std::fs::rename(&tmp, path));
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(io(e));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_location_is_parsed_once_into_keys_and_indices_and_prints_back() {
        let cases = [
            ("joints[3].link.inertia", "joints[3].link.inertia"),
            ("scenario.weights.velocity", "scenario.weights.velocity"),
            ("robot.joints.2.mass", "robot.joints[2].mass"),
            ("bounds[0][1]", "bounds[0][1]"),
            ("x", "x"),
            ("", ""),
        ];
        for (text, shown) in cases {
            assert_eq!(Loc::parse(text).to_string(), shown, "{text}");
        }
        assert_eq!(
            Loc::parse("joints[3].link").0,
            vec![
                Key::Field("joints".into()),
                Key::Index(3),
                Key::Field("link".into())
            ]
        );
    }

    #[test]
    fn numbers_in_messages_are_rounded_but_keep_their_side_of_a_bound() {
        assert_eq!(round(2.0943951023931953, 4), "2.094");
        assert_eq!(round(-120.00000000000001, 4), "-120");
        assert_eq!(round(1.5e-7, 4), "1.5e-7");
        assert_eq!(round(0.0, 4), "0");
        assert_eq!(round(f64::INFINITY, 4), "inf");
        let hi = 2.0943951023931953;
        assert_eq!(digits_apart(2.5, &[-hi, hi]), 4);
        let d = digits_apart(2.0944, &[-hi, hi]);
        assert_eq!(d, 7);
        assert_eq!(round(2.0944, d), "2.0944");
        assert_eq!(round(hi, d), "2.094395");
        assert!(digits_apart(hi + 1e-15, &[-hi, hi]) >= 16);
    }

    #[test]
    fn an_error_inside_a_table_and_a_file_keeps_its_location_as_data() {
        let e = Error::invalid("weights.velocity", "must be >= 0")
            .within("scenario")
            .in_file("plan.toml");
        assert_eq!(
            e.to_string(),
            "plan.toml: scenario.weights.velocity: must be >= 0"
        );
        let Error::Invalid { loc, .. } = e else {
            panic!("an Invalid error")
        };
        assert_eq!(loc.keys().len(), 3);
    }
}
